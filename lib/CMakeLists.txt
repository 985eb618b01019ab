# The core: no VTK, no Python.
add_library(grin_core
  grin/file.cpp
  grin/flow/flow_scene.cpp
  grin/flow/flow_grid.cpp
  grin/flow/phase_object.cpp
  grin/flow/schlieren.cpp
  grin/geometry/clearance.cpp
  grin/geometry/geometry.cpp
  grin/geometry/mesh.cpp
  grin/geometry/shape_bvh.cpp
  grin/geometry/shapes.cpp
  grin/integrators.cpp
  grin/io/exr.cpp
  grin/io/field.cpp
  grin/io/picture.cpp
  grin/light/photon_tracer.cpp
  grin/light/receiver.cpp
  grin/light/source.cpp
  grin/light/spectrum.cpp
  grin/light/camera.cpp
  grin/light/photon_map.cpp
  grin/light/scene_lights.cpp
  grin/adjoint.cpp
  grin/medium.cpp
  grin/media/analytic.cpp
  grin/media/dense.cpp
  grin/media/dispersive.cpp
  grin/media/gas.cpp
  grin/media/stored_gradient.cpp
  grin/media/vdb.cpp
  grin/media/vdb_guard.cpp
  grin/media/vdb_pair_avx.cpp
  grin/media/vdb_quad_avx512.cpp
  grin/media/voxelize.cpp
  grin/scene.cpp
  grin/seeds.cpp
  grin/settings.cpp
  grin/tracer.cpp
)
# The two files built with wider instructions than the baseline: the grid's two- and four-point
# kernels, called only where the CPU has AVX or AVX-512F (media/vdb_pair.h), without fused
# multiply-adds, so that they give the portable kernel's results bit for bit.
set_source_files_properties(grin/media/vdb_pair_avx.cpp PROPERTIES COMPILE_OPTIONS "-mavx;-ffp-contract=off")
set_source_files_properties(grin/media/vdb_quad_avx512.cpp PROPERTIES COMPILE_OPTIONS "-mavx512f;-ffp-contract=off")
target_include_directories(grin_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(grin_core PUBLIC TBB::tbb OpenVDB::openvdb PRIVATE OpenEXR::OpenEXR nlohmann_json::nlohmann_json embree assimp::assimp nanoflann::nanoflann)
# The checked blosc block reader (media/vdb_guard.cpp) calls blosc itself.
find_path(GRIN_BLOSC_INCLUDE_DIR blosc.h REQUIRED)
find_library(GRIN_BLOSC_LIBRARY blosc REQUIRED)
target_include_directories(grin_core PRIVATE ${GRIN_BLOSC_INCLUDE_DIR})
target_link_libraries(grin_core PRIVATE ${GRIN_BLOSC_LIBRARY})
target_compile_options(grin_core PRIVATE $<$<CONFIG:Release>:-O3>)
