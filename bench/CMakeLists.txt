# The benchmarks (`grin bench ...`): a library of their own, linked into the grin program.
add_library(grin_bench STATIC bench.cpp bench_camera.cpp bench_geometry.cpp bench_limits.cpp bench_photons.cpp
            bench_scaling.cpp bench_stability.cpp bench_vdb.cpp grid_steps.cpp)
target_include_directories(grin_bench PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(grin_bench PUBLIC grin_core grin_vtk nlohmann_json::nlohmann_json)
target_compile_options(grin_bench PRIVATE $<$<CONFIG:Release>:-O3>)
