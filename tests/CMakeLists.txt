find_package(Catch2 2 REQUIRED)
include(Catch)

add_executable(grin_tests
  test_main.cpp
  test_exact.cpp
  test_stored_gradient.cpp
  test_convergence.cpp
  test_scene.cpp
  test_geometry.cpp
  test_vdb.cpp
  test_stability.cpp
  test_light.cpp
  test_surface_stability.cpp
  test_faces.cpp
  test_photon_map.cpp
  test_camera.cpp
  test_camera_light.cpp
  test_flow.cpp
  test_camera_convergence.cpp
  test_camera_reference.cpp
  test_reliability.cpp
  test_photon_share.cpp
  test_shape_search.cpp
  test_ray_walk.cpp
  test_adjoint.cpp
  test_lens.cpp
  test_chromatic.cpp
)
target_include_directories(grin_tests PRIVATE ${PROJECT_SOURCE_DIR}/bench)
target_link_libraries(grin_tests PRIVATE grin_core Catch2::Catch2 nlohmann_json::nlohmann_json)
target_compile_definitions(grin_tests PRIVATE GRIN_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
catch_discover_tests(grin_tests)

if(GRIN_BUILD_VTK)
  add_executable(grin_vtk_tests test_main.cpp test_vtk.cpp test_vtk_camera.cpp)
  target_link_libraries(grin_vtk_tests PRIVATE grin_vtk Catch2::Catch2)
  catch_discover_tests(grin_vtk_tests)
  # vtkGrinRayTracer in VTK pipelines (test_vtk_filters.cpp).
  add_executable(grin_vtk_filter_tests test_main.cpp test_vtk_filters.cpp test_vtk_field.cpp)
  target_link_libraries(grin_vtk_filter_tests PRIVATE grin_vtk VTK::FiltersCore VTK::FiltersSources Catch2::Catch2)
  target_compile_definitions(grin_vtk_filter_tests PRIVATE GRIN_DATA_DIR="${PROJECT_SOURCE_DIR}/data"
                             GRIN_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data")
  vtk_module_autoinit(TARGETS grin_vtk_filter_tests MODULES VTK::FiltersCore VTK::FiltersSources)
  catch_discover_tests(grin_vtk_filter_tests)
  # The example pipeline (apps/example_pipeline.cpp) writes a VTP; a hidden Catch2 case checks it.
  file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/example)
  add_test(NAME example.pipeline_runs
           COMMAND $<TARGET_FILE:grin_example_pipeline> ${PROJECT_SOURCE_DIR}/data/scenes/fiber.json
                   ${CMAKE_CURRENT_BINARY_DIR}/example/fiber.vtp 9)
  set_tests_properties(example.pipeline_runs PROPERTIES FIXTURES_SETUP grin_example_vtp
                       PASS_REGULAR_EXPRESSION "^9 rays")
  add_test(NAME example.pipeline_output COMMAND $<TARGET_FILE:grin_vtk_filter_tests> "[.example]")
  set_tests_properties(example.pipeline_output PROPERTIES FIXTURES_REQUIRED grin_example_vtp
                       ENVIRONMENT "GRIN_EXAMPLE_VTP=${CMAKE_CURRENT_BINARY_DIR}/example/fiber.vtp;GRIN_EXAMPLE_RAYS=9")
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

# The ParaView plugin (plugins/paraview/GrinPlugin.py) in ParaView's own Python, headless, when
# pvpython is there: system-wide, or unpacked into .paraview/ by scripts/setup (docs/paraview.md).
if(GRIN_BUILD_PYTHON)
  find_program(GRIN_PVPYTHON NAMES pvpython pvbatch HINTS ${PROJECT_SOURCE_DIR}/.paraview/usr/bin)
  if(GRIN_PVPYTHON)
    set(_grin_pv_env "GRIN_BUILD_DIR=${PROJECT_BINARY_DIR}")
    if(EXISTS ${PROJECT_SOURCE_DIR}/.paraview/usr/lib/python3/dist-packages)
      list(APPEND _grin_pv_env
           "GRIN_PARAVIEW_PYTHONPATH=${PROJECT_SOURCE_DIR}/.paraview/usr/lib/python3/dist-packages")
    endif()
    # Through scripts/pv, as docs/paraview.md runs it (the Python path set, Xvfb without a display).
    get_filename_component(_grin_pv_name ${GRIN_PVPYTHON} NAME)
    add_test(NAME paraview.plugin_pipeline
             COMMAND ${PROJECT_SOURCE_DIR}/scripts/pv ${_grin_pv_name} ${CMAKE_CURRENT_SOURCE_DIR}/paraview/plugin_pipeline.py
                     ${CMAKE_CURRENT_BINARY_DIR}/paraview)
    set_tests_properties(paraview.plugin_pipeline PROPERTIES ENVIRONMENT "${_grin_pv_env}"
                         TIMEOUT 300)
    # pvbatch under mpiexec: the tracer's seeds split over 2 processes (plugin_mpi.py).
    find_program(GRIN_PVBATCH NAMES pvbatch HINTS ${PROJECT_SOURCE_DIR}/.paraview/usr/bin)
    if(GRIN_PVBATCH AND GRIN_MPI AND MPIEXEC_EXECUTABLE)
      add_test(NAME paraview.plugin_mpi
               COMMAND ${PROJECT_SOURCE_DIR}/scripts/pv ${MPIEXEC_EXECUTABLE} -n 2 --oversubscribe
                       --allow-run-as-root pvbatch ${CMAKE_CURRENT_SOURCE_DIR}/paraview/plugin_mpi.py
                       ${CMAKE_CURRENT_BINARY_DIR}/paraview_mpi)
      set_tests_properties(paraview.plugin_mpi PROPERTIES TIMEOUT 300
                           ENVIRONMENT "GRIN_BUILD_DIR=${PROJECT_BINARY_DIR}")
    endif()
  else()
    message(STATUS "pvpython not found: no test of the ParaView plugin")
  endif()
endif()

# grin under mpiexec (docs/mpi.md): 1, 2 and 3 processes (oversubscribed) x 1 and 2 threads
# against the plain run, every output bitwise; and the faults. Only in a build with MPI.
if(GRIN_BUILD_VTK AND GRIN_MPI AND MPIEXEC_EXECUTABLE)
  find_package(Python3 COMPONENTS Interpreter)
  set(_grin_mpi_run ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/mpi/mpi_runs.py
      $<TARGET_FILE:grin> ${MPIEXEC_EXECUTABLE} ${CMAKE_CURRENT_BINARY_DIR}/mpi)
  set(_grin_scenes ${PROJECT_SOURCE_DIR}/data/scenes)
  foreach(ranks 1 2 3)
    foreach(threads 1 2)
      # Receivers: a curved fiber, and surfaces with Fresnel branching.
      add_test(NAME mpi.render_fiber_led_n${ranks}_t${threads}
               COMMAND ${_grin_mpi_run} same ${ranks} ${threads} --
                       render ${_grin_scenes}/fiber_led.json -o OUT --photons 30000)
      add_test(NAME mpi.render_stepped_fiber_led_n${ranks}_t${threads}
               COMMAND ${_grin_mpi_run} same ${ranks} ${threads} --
                       render ${_grin_scenes}/stepped_fiber_led.json -o OUT --photons 10000 --paths 20)
      # Cameras: pixels split by tiles, progressive photon passes shared by the processes.
      add_test(NAME mpi.render_camera_n${ranks}_t${threads}
               COMMAND ${_grin_mpi_run} same ${ranks} ${threads} --
                       render ${CMAKE_CURRENT_SOURCE_DIR}/data/mpi_camera.json -o OUT --photons 20000 --passes 3)
    endforeach()
    if(ranks GREATER 1)
      # The quality stop (sums over the pixels formed by tiles) and k-nearest estimates.
      add_test(NAME mpi.render_camera_quality_n${ranks}
               COMMAND ${_grin_mpi_run} same ${ranks} 2 --
                       render ${CMAKE_CURRENT_SOURCE_DIR}/data/mpi_camera.json -o OUT --photons 10000 --quality 0.3)
      add_test(NAME mpi.render_camera_knearest_n${ranks}
               COMMAND ${_grin_mpi_run} same ${ranks} 2 --
                       render ${CMAKE_CURRENT_SOURCE_DIR}/data/mpi_camera.json -o OUT --photons 20000 --k-nearest)
    endif()
    add_test(NAME mpi.trace_fiber_n${ranks}
             COMMAND ${_grin_mpi_run} same ${ranks} 2 -- trace ${_grin_scenes}/fiber.json -o OUT.vtp)
    add_test(NAME mpi.trace_fiber_pvtp_n${ranks}
             COMMAND ${_grin_mpi_run} same ${ranks} 1 -- trace ${_grin_scenes}/fiber.json -o OUT.pvtp)
  endforeach()
  add_test(NAME mpi.fault_bad_input
           COMMAND ${_grin_mpi_run} bad-input ${_grin_scenes}/fiber_led.json
                   ${CMAKE_CURRENT_SOURCE_DIR}/data/bad_medium.json)
  add_test(NAME mpi.fault_exception COMMAND ${_grin_mpi_run} exception ${_grin_scenes}/fiber_led.json)
  add_test(NAME mpi.fault_killed COMMAND ${_grin_mpi_run} killed ${_grin_scenes}/fiber_led.json)
  set_tests_properties(mpi.fault_bad_input mpi.fault_exception mpi.fault_killed PROPERTIES TIMEOUT 180)
endif()

# A grin built without MPI refuses to run as several processes under mpiexec (each would run
# the whole job into the same files): a clear message once, exit 1, no output.
if(GRIN_BUILD_VTK AND NOT GRIN_MPI)
  find_program(GRIN_MPIEXEC NAMES mpiexec)
  if(GRIN_MPIEXEC)
    find_package(Python3 COMPONENTS Interpreter)
    add_test(NAME mpi.refused_without_mpi
             COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/mpi/mpi_runs.py
                     $<TARGET_FILE:grin> ${GRIN_MPIEXEC} ${CMAKE_CURRENT_BINARY_DIR}/mpi
                     refused ${PROJECT_SOURCE_DIR}/data/scenes/fiber_led.json)
    set_tests_properties(mpi.refused_without_mpi PROPERTIES TIMEOUT 120)
  endif()
endif()
