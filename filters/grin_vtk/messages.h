// VTK's errors and warnings routed into grin's own messages (docs/bad-inputs.md).
//
// A VTK reader that fails prints its reason through vtkOutputWindow and returns empty data; grin
// then knows only that the data is missing. routeVtkMessages() installs an output window that
// prints nothing and keeps the messages instead, so that the error grin reports can say what
// VTK found (the XML parser's line and column, a missing array, a truncated binary block).
#pragma once

#include <string>

namespace grin::vtk {

/// Installs grin's output window once per process (idempotent, thread-safe).
void routeVtkMessages();
/// The first message kept since the last call (the cause; what follows reports its
/// consequences), reduced to "vtkClass: text" and at most about 400 characters; clears it.
/// Empty when routing is off or nothing was said.
std::string takeVtkMessages();

}  // namespace grin::vtk
