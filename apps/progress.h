// Progress on stderr: carriage-return updates on a terminal; a whole line at every
// tenth of the work when stderr is a file or a pipe (a log then reads line by line).
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <string>

namespace grin::apps {

class Progress {
 public:
  explicit Progress(bool quiet) : mQuiet(quiet), mTerminal(isatty(2) == 1) {}
  /// `text` is what is done so far ("photons 1000 / 5000"); `done` of `total` the fraction.
  void update(const std::string& text, std::int64_t done, std::int64_t total) {
    if (mQuiet || total <= 0) return;
    if (mTerminal) {
      std::fprintf(stderr, "\r  %s", text.c_str());
      mOpen = true;
      if (done >= total) finish();
      return;
    }
    const int tenth = static_cast<int>(10 * done / total);
    if (tenth > mTenth) {
      mTenth = tenth;
      std::fprintf(stderr, "  %s\n", text.c_str());
    }
  }
  /// Ends a terminal's updating line.
  void finish() {
    if (mOpen) std::fprintf(stderr, "\n");
    mOpen = false;
  }
  ~Progress() { finish(); }

 private:
  bool mQuiet, mTerminal, mOpen = false;
  int mTenth = 0;
};

}  // namespace grin::apps
