cmake_minimum_required(VERSION 3.18)
project(grin VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)

option(GRIN_BUILD_TESTS "Build the Catch2 tests" ON)
option(GRIN_BUILD_VTK "Build the VTK filters and the grin program" ON)
option(GRIN_BUILD_PYTHON "Build the Python module grin._native (pybind11, no VTK)" ON)
option(GRIN_FUZZ "Build the libFuzzer targets (clang; scripts/fuzz)" OFF)
option(GRIN_MPI "grin render and trace across processes under mpiexec (when MPI is found)" ON)

add_compile_options(-Wall -Wextra -Wpedantic)
# Math functions need not set errno (grin never reads it after them): GCC then computes sqrt
# with the instruction alone. With errno, it called libm's sqrt for one evaluation of each step of
# the fast path, spilling some 17 registers around the call. The
# values are the same bit for bit (sqrt is correctly rounded either way); no other math is
# relaxed (no -ffast-math).
add_compile_options(-fno-math-errno)
# No straight-line (SLP) vectorization: GCC packs pairs of neighbouring doubles into one 16-byte
# load or store, and where the pair was written by two 8-byte stores a moment before (a struct
# filled field by field, then copied; a Vec3 set one component at a time, then read whole) the
# load cannot take its value from the store buffer and waits for both stores to reach the cache.
# The ray walk's state and the surface decisions are such structs, copied at every step and
# event. Without it the fast path runs 1.2x faster, the graded render 1.04x, the stepped fiber
# 1.02x, the bare loops and the grid route unchanged (docs/benchmarks.md, section 8); the loops
# that gain from vectors say so with explicit vector types, which this does not touch. Results
# are the same bit for bit (the same IEEE operations, paired or not).
add_compile_options(-fno-tree-slp-vectorize)
# A build for the host CPU (-march=native: AVX2, AVX-512 where the CPU has them). Off by
# default: the portable build runs on any x86-64 and is the one whose results the tests and
# shipped scenes pin. scripts/setup sets it from GRIN_NATIVE=1 (README.md).
option(GRIN_NATIVE "Build for the host CPU (-march=native), not portable x86-64" OFF)
if(GRIN_NATIVE)
  # Fused multiply-adds only where the code asks for them: GCC otherwise fuses the same step
  # differently in each place it is inlined, and the fast path would then stop giving the
  # general path's rays bit for bit.
  add_compile_options(-march=native -ffp-contract=off)
endif()

# Order matters (see shared/DEPENDENCIES.md): TBB by config before VTK, then OpenVDB's module.
find_package(TBB CONFIG REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
if(GRIN_BUILD_VTK)
  find_package(VTK REQUIRED COMPONENTS CommonCore CommonDataModel IOXML IOImage FiltersCore)
  find_package(CLI11 REQUIRED)
endif()
# OpenVDB ships a find module, not a config.
find_path(GRIN_OPENVDB_MODULE_DIR FindOpenVDB.cmake
          PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB /usr/lib/cmake/OpenVDB
                /usr/local/lib/cmake/OpenVDB NO_DEFAULT_PATH)
if(GRIN_OPENVDB_MODULE_DIR)
  list(APPEND CMAKE_MODULE_PATH ${GRIN_OPENVDB_MODULE_DIR})
endif()
find_package(OpenVDB REQUIRED)
find_package(embree 3 REQUIRED)
find_package(assimp REQUIRED)
find_package(OpenEXR 3 REQUIRED)  # target OpenEXR::OpenEXR (receiver and camera images)
find_package(nanoflann REQUIRED)  # photon maps (header-only kd-tree)
# MPI (docs/mpi.md): only the grin program's small layer (apps/parallel.cpp) uses it; lib/ is
# free of it. Without MPI everything builds and runs as one process.
if(GRIN_MPI AND GRIN_BUILD_VTK)
  find_package(MPI COMPONENTS CXX)
  if(NOT MPI_CXX_FOUND)
    message(STATUS "MPI not found: grin runs as one process (GRIN_MPI off)")
    set(GRIN_MPI OFF)
  endif()
endif()

add_subdirectory(lib)
if(GRIN_BUILD_VTK)
  add_subdirectory(filters)
  add_subdirectory(bench)
  add_subdirectory(apps)
endif()
if(GRIN_BUILD_PYTHON)
  add_subdirectory(python)
endif()
if(GRIN_FUZZ)
  add_subdirectory(fuzz)
endif()
if(GRIN_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
