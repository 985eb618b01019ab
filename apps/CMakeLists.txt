add_executable(grin main.cpp bench.cpp)
target_link_libraries(grin PRIVATE grin_core grin_vtk CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_options(grin PRIVATE $<$<CONFIG:Release>:-O3>)
