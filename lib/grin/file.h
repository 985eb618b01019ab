/// @file file.h
/// @brief Writing files whole or not at all: into a temporary beside each, renamed into place;
/// and the set of files a run writes, checked before the work and renamed together after it.
#pragma once

#include <functional>
#include <string>
#include <vector>

namespace grin {

/// Calls `write(tmp)` to write a temporary file in `path`'s folder, then renames it to `path`.
/// If `write` returns false or throws, or the rename fails, the temporary is removed and
/// grin::Error names `path` and `what` ("the PNG file"); an existing `path` is left untouched.
/// While an OutputSet that holds `path` is open, the temporary is the set's and the rename
/// waits for OutputSet::commit.
void writeAtomically(const std::string& path, const std::string& what,
                     const std::function<bool(const std::string& tmp)>& write);

/// Writes `text` to `path` with writeAtomically.
void writeTextAtomically(const std::string& path, const std::string& text);

/// Throws grin::Error unless `path` names a regular file (or a link to one) that may be opened:
/// "no such file", "is a folder", "is not a regular file (a FIFO, a device or a socket)" or a NUL
/// byte in the name, each naming `path` and `what` ("the BOS pattern"). A FIFO or a device would
/// block the reader or feed it without end.
void requireRegularFile(const std::string& path, const std::string& what);

/// The files one run writes, all of them or none (docs/bad-inputs.md).
///
/// Before the work: add() every output and addInput() every file the run reads, then check():
/// it refuses an output that is an input, or another output, or a folder (or a name ending in a
/// separator), or an existing file (unless `overwrite`), or anything but a regular file (a
/// device, FIFO or socket: never replaced, even with `overwrite`), or a name too long for its
/// folder (with the temporary's prefix and suffix), and makes and removes a probe file where
/// each output goes, so an unwritable place fails before any work. Nothing of the set exists during the work:
/// writeAtomically creates an output's temporary (and the folders it needs) when it writes it,
/// and commit() renames them all into place at the end. If the set is destroyed uncommitted (an
/// error), or the process gets SIGINT or SIGTERM, the temporaries and the folders made for them
/// are removed; a run killed outright (SIGKILL) during its work leaves nothing either.
/// @warning One set open at a time, in the main thread.
class OutputSet {
 public:
  explicit OutputSet(bool overwrite);
  ~OutputSet();
  OutputSet(const OutputSet&) = delete;
  OutputSet& operator=(const OutputSet&) = delete;

  void add(const std::string& path);
  void addInput(const std::string& path);
  /// Checks the outputs against each other and the inputs; the first call also creates the
  /// temporaries. May be called again after more addInput() (inputs found while loading).
  void check();
  /// Renames every written temporary into place; removes those never written.
  void commit();

  /// The temporary for `path` if the open set holds it, else empty (for writeAtomically):
  /// creates the folders it needs, and from then on the set removes it unless committed.
  static std::string beginWrite(const std::string& path);
  /// Marks the temporary of `path` written (for writeAtomically).
  static void markWritten(const std::string& path);

 private:
  struct Output {
    std::string path, key, tmp;
    bool started = false;  ///< its temporary (and folders) may exist
    bool written = false;
  };
  void cleanUp();

  bool mOverwrite;
  bool mPrepared = false, mCommitted = false;
  std::vector<Output> mOutputs;
  std::vector<std::string> mInputs;
  std::vector<std::string> mCreatedDirs;  ///< deepest last
};

}  // namespace grin
