add_executable(grin main.cpp camera_render.cpp convert.cpp parallel.cpp python_command.cpp render.cpp
                    schlieren.cpp trace_pieces.cpp)
target_link_libraries(grin PRIVATE grin_core grin_vtk grin_bench CLI11::CLI11 nlohmann_json::nlohmann_json)
if(GRIN_MPI)
  # parallel.cpp alone includes mpi.h (the C API; the C++ bindings are skipped).
  target_link_libraries(grin PRIVATE MPI::MPI_CXX)
  set_source_files_properties(parallel.cpp PROPERTIES COMPILE_DEFINITIONS GRIN_WITH_MPI)
endif()
target_compile_options(grin PRIVATE $<$<CONFIG:Release>:-O3>)
# `grin reconstruct` and `grin bench reconstruct` run Python modules (apps/python_command.cpp):
# the interpreter the build was configured with, the package's source and build folders.
if(Python3_EXECUTABLE)
  set(_grin_python "${Python3_EXECUTABLE}")
else()
  set(_grin_python "python3")
endif()
set_source_files_properties(python_command.cpp PROPERTIES COMPILE_DEFINITIONS
  "GRIN_PYTHON_EXECUTABLE=\"${_grin_python}\";GRIN_PYTHON_PATH=\"${PROJECT_SOURCE_DIR}/python:${PROJECT_BINARY_DIR}/python\"")

# The example VTK pipeline (example_pipeline.cpp): seed points -> vtkGrinRayTracer -> writer.
add_executable(grin_example_pipeline example_pipeline.cpp)
target_link_libraries(grin_example_pipeline PRIVATE grin_vtk VTK::FiltersCore VTK::FiltersSources)
vtk_module_autoinit(TARGETS grin_example_pipeline MODULES VTK::FiltersCore VTK::FiltersSources)
