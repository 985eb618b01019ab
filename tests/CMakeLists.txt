find_package(Catch2 2 REQUIRED)
include(Catch)

add_executable(grin_tests
  test_main.cpp
  test_exact.cpp
  test_convergence.cpp
  test_scene.cpp
  test_vdb.cpp
)
target_link_libraries(grin_tests PRIVATE grin_core Catch2::Catch2)
target_compile_definitions(grin_tests PRIVATE GRIN_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
catch_discover_tests(grin_tests)

if(GRIN_BUILD_VTK)
  add_executable(grin_vtk_tests test_main.cpp test_vtk.cpp)
  target_link_libraries(grin_vtk_tests PRIVATE grin_vtk Catch2::Catch2)
  catch_discover_tests(grin_vtk_tests)
  # The command line end to end: a shipped scene, a malformed one.
  add_test(NAME cli.trace_fiber
           COMMAND $<TARGET_FILE:grin> trace ${PROJECT_SOURCE_DIR}/data/scenes/fiber.json
                   -o ${CMAKE_CURRENT_BINARY_DIR}/cli/fiber.vtp --overwrite -q)
  add_test(NAME cli.rejects_bad_scene
           COMMAND $<TARGET_FILE:grin> trace ${PROJECT_SOURCE_DIR}/tests/data/bad_medium.json
                   -o ${CMAKE_CURRENT_BINARY_DIR}/cli/bad.vtp)
  set_tests_properties(cli.rejects_bad_scene PROPERTIES
                       PASS_REGULAR_EXPRESSION "bad_medium.json: /medium/n0: must be a number > 0")
endif()
