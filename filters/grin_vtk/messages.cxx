#include "grin_vtk/messages.h"

#include <vtkLogger.h>
#include <vtkObjectFactory.h>
#include <vtkOutputWindow.h>
#include <vtkSmartPointer.h>

#include <cctype>
#include <mutex>
#include <regex>
#include <sstream>

namespace grin::vtk {
namespace {

std::mutex gMutex;
std::string gKept;
constexpr std::size_t kLimit = 400;

/// "ERROR: In /path/file.cxx, line 364\nvtkXMLDataParser (0x5647...): Error parsing XML ...\n\n"
/// becomes "vtkXMLDataParser: Error parsing XML ...": the first line after the header, without
/// object addresses.
std::string reduce(const char* text) {
  static const std::regex address(R"( ?\(0x[0-9a-fA-F]+\))");
  std::istringstream in(text ? text : "");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("ERROR: In ", 0) == 0 || line.rfind("Warning: In ", 0) == 0 ||
        line.rfind("Generic Warning: In ", 0) == 0)
      continue;
    line = std::regex_replace(line, address, "");
    while (!line.empty() && std::isspace(static_cast<unsigned char>(line.back()))) line.pop_back();
    if (!line.empty()) return line;
  }
  return {};
}

class KeepingOutputWindow : public vtkOutputWindow {
 public:
  static KeepingOutputWindow* New();
  vtkTypeMacro(KeepingOutputWindow, vtkOutputWindow);
  void DisplayText(const char* text) override { keep(text); }
  void DisplayErrorText(const char* text) override { keep(text); }
  void DisplayWarningText(const char* text) override { keep(text); }
  void DisplayGenericWarningText(const char* text) override { keep(text); }
  void DisplayDebugText(const char*) override {}

 private:
  static void keep(const char* text) {
    const std::string m = reduce(text);
    if (m.empty()) return;
    // The first message is the cause; what follows reports its consequences (the pipeline's
    // failed request) and is dropped.
    std::lock_guard<std::mutex> lock(gMutex);
    if (!gKept.empty()) return;
    gKept = m.size() > kLimit ? m.substr(0, kLimit) + "..." : m;
  }
};
vtkStandardNewMacro(KeepingOutputWindow);

}  // namespace

void routeVtkMessages() {
  static std::once_flag once;
  std::call_once(once, [] {
    auto w = vtkSmartPointer<KeepingOutputWindow>::New();
    vtkOutputWindow::SetInstance(w);
    vtkLogger::SetStderrVerbosity(vtkLogger::VERBOSITY_OFF);  // VTK's logger would print them too
  });
}

std::string takeVtkMessages() {
  std::lock_guard<std::mutex> lock(gMutex);
  std::string m;
  m.swap(gKept);
  return m;
}

}  // namespace grin::vtk
