# grin._native: the pybind11 module over lib/ (never links VTK: see shared/DEPENDENCIES.md).
#
# The extension lands in <build>/python/grin/. python/grin/__init__.py extends the package's
# __path__ with every sys.path entry's grin/ folder (pkgutil.extend_path), so with python/ and
# <build>/python/ on sys.path (scripts/setup writes the .pth) `import grin._native` works.
# Under scikit-build-core (pip install) it is installed next to the pure-Python files instead.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)

pybind11_add_module(grin_native MODULE src/grin_native.cpp)
set_target_properties(grin_native PROPERTIES
  OUTPUT_NAME _native
  LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python/grin)
target_link_libraries(grin_native PRIVATE grin_core)
target_compile_options(grin_native PRIVATE $<$<CONFIG:Release>:-O3>)

if(SKBUILD)
  # pip install: the module and the core library (a shared one when OpenVDB's find module turns
  # BUILD_SHARED_LIBS on) go into the package folder; the module finds the library next to it.
  set_target_properties(grin_native PROPERTIES INSTALL_RPATH "$ORIGIN")
  install(TARGETS grin_native LIBRARY DESTINATION grin)
  get_target_property(_grin_core_type grin_core TYPE)
  if(_grin_core_type STREQUAL "SHARED_LIBRARY")
    install(TARGETS grin_core LIBRARY DESTINATION grin)
  endif()
endif()
