# VTK face: ray paths and (later) receivers as VTK data, for ParaView-style pipelines.
# libpng checks a BOS pattern whole before VTK's reader reads it (grin_vtk/flow_images.cxx).
find_package(PNG REQUIRED)
add_library(grin_vtk
  grin_vtk/paths.cxx
  grin_vtk/image.cxx
  grin_vtk/receiver.cxx
  grin_vtk/camera_image.cxx
  grin_vtk/field.cxx
  grin_vtk/flow_images.cxx
  grin_vtk/vtkGrinRayTracer.cxx
  grin_vtk/vtkGrinReceiver.cxx
  grin_vtk/vtkGrinVDBReader.cxx
  grin_vtk/volume.cxx
  grin_vtk/messages.cxx
)
target_include_directories(grin_vtk PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(grin_vtk PUBLIC grin_core VTK::CommonCore VTK::CommonDataModel VTK::CommonExecutionModel VTK::IOXML VTK::IOImage PRIVATE VTK::FiltersCore nlohmann_json::nlohmann_json PNG::PNG)
vtk_module_autoinit(TARGETS grin_vtk MODULES VTK::CommonCore VTK::CommonDataModel VTK::IOXML VTK::IOImage VTK::FiltersCore)
