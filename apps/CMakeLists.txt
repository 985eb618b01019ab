add_executable(grin main.cpp camera_render.cpp convert.cpp parallel.cpp render.cpp schlieren.cpp
                    trace_pieces.cpp)
target_link_libraries(grin PRIVATE grin_core grin_vtk grin_bench CLI11::CLI11 nlohmann_json::nlohmann_json)
if(GRIN_MPI)
  # parallel.cpp alone includes mpi.h (the C API; the C++ bindings are skipped).
  target_link_libraries(grin PRIVATE MPI::MPI_CXX)
  set_source_files_properties(parallel.cpp PROPERTIES COMPILE_DEFINITIONS GRIN_WITH_MPI)
endif()
target_compile_options(grin PRIVATE $<$<CONFIG:Release>:-O3>)

# The example VTK pipeline (example_pipeline.cpp): seed points -> vtkGrinRayTracer -> writer.
add_executable(grin_example_pipeline example_pipeline.cpp)
target_link_libraries(grin_example_pipeline PRIVATE grin_vtk VTK::FiltersCore VTK::FiltersSources)
vtk_module_autoinit(TARGETS grin_example_pipeline MODULES VTK::FiltersCore VTK::FiltersSources)
