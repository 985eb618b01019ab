# The benchmarks (`grin bench ...`): a library of their own, linked into the grin program.
add_library(grin_bench STATIC bench.cpp bench_camera.cpp bench_geometry.cpp bench_limits.cpp bench_photons.cpp
            bench_scaling.cpp bench_stability.cpp bench_vdb.cpp grid_steps.cpp bare_native.cpp
            lanes.cpp lanes_avx2.cpp lanes_avx512.cpp)
target_include_directories(grin_bench PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(grin_bench PUBLIC grin_core grin_vtk nlohmann_json::nlohmann_json)
target_compile_options(grin_bench PRIVATE $<$<CONFIG:Release>:-O3>)
# The bare loop for the build host's CPU, whatever GRIN_NATIVE is (bare_native.cpp: run only on a
# CPU that has what it was compiled for), as GCC compiles it at -O3 for that CPU: with the
# straight-line vectorization the project's own code goes without (CMakeLists.txt).
set_source_files_properties(bare_native.cpp PROPERTIES COMPILE_OPTIONS "-march=native;-ftree-slp-vectorize")
# Rays in SIMD lanes (lanes.h): each instruction set's loop in a file of its own, without fused
# multiply-adds so that the lanes round as the scalar loop does. xsimd is header-only.
find_path(GRIN_XSIMD_INCLUDE xsimd/xsimd.hpp REQUIRED)
target_include_directories(grin_bench PRIVATE ${GRIN_XSIMD_INCLUDE})
# Their gathers of a stencil's values into lanes are built by the straight-line vectorizer:
# without it the grid step in lanes runs at a half to a third of its speed.
set_source_files_properties(lanes.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off;-ftree-slp-vectorize")
set_source_files_properties(lanes_avx2.cpp PROPERTIES COMPILE_OPTIONS "-mavx2;-ffp-contract=off;-ftree-slp-vectorize")
# GCC 12's own _mm512_sqrt_pd (its _mm512_undefined_pd) trips -Wmaybe-uninitialized there.
set_source_files_properties(lanes_avx512.cpp PROPERTIES COMPILE_OPTIONS
                            "-mavx512f;-ffp-contract=off;-Wno-maybe-uninitialized;-ftree-slp-vectorize")
