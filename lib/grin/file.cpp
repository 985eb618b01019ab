#include "grin/file.h"

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "grin/error.h"

namespace grin {
namespace fs = std::filesystem;

namespace {

fs::path temporaryPath(const fs::path& target) {
  return target.parent_path() / (".~" + target.filename().string() + ".partial" + target.extension().string());
}

/// One spelling per file: absolute, with symbolic links of the existing part resolved.
std::string keyOf(const std::string& path) {
  std::error_code ec;
  fs::path p = fs::weakly_canonical(fs::absolute(path), ec);
  if (ec) p = fs::absolute(path).lexically_normal();
  return p.string();
}

/// `path` with each NUL byte shown as \0 (a message printed as a C string would end there).
std::string showNul(const std::string& path) {
  std::string out;
  for (char c : path) out += c == '\0' ? std::string("\\0") : std::string(1, c);
  return out;
}

// The open set, and what a signal handler removes: plain C strings, set up before the handler
// is armed and not changed while it is.
OutputSet* gOpen = nullptr;
std::vector<std::string> gSignalFiles, gSignalDirs;
volatile sig_atomic_t gArmed = 0;
struct sigaction gOldInt, gOldTerm;

// The handler's lists change only while it is disarmed (reserved beforehand: no reallocation).
void addForSignal(std::vector<std::string>& list, const std::string& path) {
  gArmed = 0;
  list.push_back(path);
  gArmed = 1;
}
void dropLastForSignal(std::vector<std::string>& list) {
  gArmed = 0;
  list.pop_back();
  gArmed = 1;
}

extern "C" void removeTemporariesAndDie(int sig) {
  if (gArmed) {
    for (const auto& f : gSignalFiles) unlink(f.c_str());
    for (auto it = gSignalDirs.rbegin(); it != gSignalDirs.rend(); ++it) rmdir(it->c_str());
  }
  signal(sig, SIG_DFL);
  raise(sig);
}

}  // namespace

void requireRegularFile(const std::string& path, const std::string& what) {
  if (path.find('\0') != std::string::npos)
    throw Error(showNul(path) + ": the path of " + what + " holds a NUL byte");
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (st.type() == fs::file_type::regular) return;
  if (st.type() == fs::file_type::not_found || st.type() == fs::file_type::none)
    throw Error(path + ": cannot open " + what + ": no such file");
  if (st.type() == fs::file_type::directory) throw Error(path + ": is a folder, not " + what);
  throw Error(path + ": is not a regular file (a FIFO, a device or a socket), not " + what);
}

void writeAtomically(const std::string& path, const std::string& what,
                     const std::function<bool(const std::string& tmp)>& write) {
  const std::string owned = OutputSet::beginWrite(path);
  if (!owned.empty()) {
    // The set removes its temporary if anything fails; it renames at commit.
    std::error_code ec;
    if (!(write(owned) && fs::exists(owned, ec))) throw Error(path + ": could not write " + what);
    OutputSet::markWritten(path);
    return;
  }
  const fs::path target(path);
  const fs::path tmp = temporaryPath(target);
  std::error_code ec;
  bool ok = false;
  try {
    ok = write(tmp.string()) && fs::exists(tmp, ec);
  } catch (...) {
    fs::remove(tmp, ec);
    throw;
  }
  if (!ok) {
    fs::remove(tmp, ec);
    throw Error(path + ": could not write " + what);
  }
  fs::rename(tmp, target, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw Error(path + ": could not move the finished file into place: " + ec.message());
  }
}

void writeTextAtomically(const std::string& path, const std::string& text) {
  writeAtomically(path, "the file", [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    out << text;
    return static_cast<bool>(out);
  });
}

// ---- OutputSet ------------------------------------------------------------------------------

OutputSet::OutputSet(bool overwrite) : mOverwrite(overwrite) {
  if (gOpen) throw Error("internal: two output sets open at once");
  gOpen = this;
}

OutputSet::~OutputSet() {
  if (!mCommitted) cleanUp();
  if (mPrepared) {
    gArmed = 0;
    sigaction(SIGINT, &gOldInt, nullptr);
    sigaction(SIGTERM, &gOldTerm, nullptr);
    gSignalFiles.clear();
    gSignalDirs.clear();
  }
  gOpen = nullptr;
}

void OutputSet::add(const std::string& path) {
  if (path.empty()) return;
  if (mPrepared) throw Error("internal: " + path + ": output added after the check");
  Output o;
  o.path = path;
  o.key = keyOf(path);
  o.tmp = temporaryPath(fs::path(path)).string();
  mOutputs.push_back(o);
}

void OutputSet::addInput(const std::string& path) {
  if (!path.empty()) mInputs.push_back(path);
}

void OutputSet::check() {
  std::error_code ec;
  for (std::size_t i = 0; i < mOutputs.size(); ++i) {
    const Output& o = mOutputs[i];
    for (std::size_t j = 0; j < i; ++j)
      if (mOutputs[j].key == o.key)
        throw Error(o.path + ": named twice as an output (also as " + mOutputs[j].path +
                    "): give each output its own file");
    for (const std::string& in : mInputs) {
      const bool same = keyOf(in) == o.key || (fs::exists(in, ec) && fs::exists(o.path, ec) &&
                                                fs::equivalent(in, o.path, ec));
      if (same) throw Error(o.path + ": is an input of this run (" + in + "); choose another output file");
    }
    if (mPrepared) continue;
    if (o.path.find('\0') != std::string::npos)
      throw Error(showNul(o.path) + ": the output's name holds a NUL byte");
    if (fs::is_directory(o.path, ec)) throw Error(o.path + ": is a folder; an output must be a file name");
    const std::string name = fs::path(o.path).filename().string();
    if (name.empty() || name == "." || name == "..")
      throw Error(o.path + ": names a folder (it ends in \"" + (name.empty() ? "/" : name) +
                  "\"); an output must be a file name");
    // The rename puts the result in place of whatever the name holds: a device or a FIFO
    // (/dev/null, say) would become a regular file.
    const fs::file_type type = fs::status(o.path, ec).type();
    if (type != fs::file_type::regular && type != fs::file_type::not_found && type != fs::file_type::none)
      throw Error(o.path + ": is not a regular file (a device, a FIFO or a socket); grin replaces only "
                  "regular files, even with --overwrite: choose another output file");
    if (fs::exists(fs::symlink_status(o.path, ec)) && !mOverwrite)
      throw Error(o.path + ": exists; pass --overwrite to replace it");
  }
  if (mPrepared) return;
  mPrepared = true;
  // Arm the signal handler first: from here on there can be files of ours to remove.
  struct sigaction sa {};
  sa.sa_handler = removeTemporariesAndDie;
  sigemptyset(&sa.sa_mask);
  gSignalFiles.clear();
  gSignalDirs.clear();
  gSignalFiles.reserve(mOutputs.size() + 1);
  gSignalDirs.reserve(64);
  sigaction(SIGINT, &sa, &gOldInt);
  sigaction(SIGTERM, &sa, &gOldTerm);
  // Nothing is created before the outputs are written (a run that fails or is killed during the
  // work leaves nothing, however late a signal is handled); but each place must take a file
  // now, so an unwritable one fails before any work: a probe file is made and removed in the
  // output's folder, or in the nearest folder that exists when the output's must be made.
  for (const Output& o : mOutputs) {
    fs::path d = fs::absolute(o.path).parent_path();
    while (!d.empty() && !fs::exists(d, ec) && d != d.parent_path()) d = d.parent_path();
    if (!fs::is_directory(d, ec)) throw Error(o.path + ": " + d.string() + " is not a folder");
    // The temporary's name is the longest this output takes (".~NAME.partial.EXT").
    long nameMax = ::pathconf(d.c_str(), _PC_NAME_MAX);
    if (nameMax <= 0) nameMax = 255;
    const std::size_t nameLength = fs::path(o.path).filename().string().size();
    const std::size_t overhead = fs::path(o.tmp).filename().string().size() - nameLength;
    if (nameLength + overhead > std::size_t(nameMax))
      throw Error(o.path + ": the file name is too long (" + std::to_string(nameLength) +
                  " bytes; at most " + std::to_string(long(nameMax) - long(overhead)) +
                  " here, as the file is first written under a longer temporary name)");
    std::string probe;
    int fd = -1, err = 0;
    for (int k = 0; k < 8 && fd < 0; ++k) {  // another name if a killed run left one
      probe = (d / (".~grin-probe-" + std::to_string(::getpid()) + "-" + std::to_string(k))).string();
      addForSignal(gSignalFiles, probe);
      fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
      err = errno;
      if (fd < 0) {
        dropLastForSignal(gSignalFiles);
        if (err != EEXIST) break;
      }
    }
    if (fd >= 0) {
      ::close(fd);
      ::unlink(probe.c_str());
      dropLastForSignal(gSignalFiles);
    }
    if (fd < 0)
      throw Error(o.path + ": cannot create a file in " + d.string() + ": " + std::strerror(err));
  }
}

std::string OutputSet::beginWrite(const std::string& path) {
  if (!gOpen || !gOpen->mPrepared || gOpen->mCommitted) return {};
  OutputSet& set = *gOpen;
  const std::string key = keyOf(path);
  for (Output& o : set.mOutputs) {
    if (o.key != key) continue;
    if (o.started) return o.tmp;
    std::error_code ec;
    // The folders the output needs, outermost first.
    std::vector<fs::path> missing;
    for (fs::path d = fs::absolute(o.path).parent_path(); !d.empty() && !fs::exists(d, ec);
         d = d.parent_path()) {
      missing.insert(missing.begin(), d);
      if (d == d.parent_path()) break;
    }
    for (const fs::path& d : missing) {
      if (!fs::create_directory(d, ec) && ec)
        throw Error(o.path + ": cannot create the folder " + d.string() + ": " + ec.message());
      set.mCreatedDirs.push_back(d.string());
      addForSignal(gSignalDirs, d.string());
    }
    const fs::path parent = fs::absolute(o.path).parent_path();
    if (!fs::is_directory(parent, ec)) throw Error(o.path + ": " + parent.string() + " is not a folder");
    addForSignal(gSignalFiles, o.tmp);
    o.started = true;
    return o.tmp;
  }
  return {};
}

void OutputSet::commit() {
  if (!mPrepared) throw Error("internal: output set committed before its check");
  std::error_code ec;
  for (Output& o : mOutputs) {
    if (!o.written) {
      if (o.started) fs::remove(o.tmp, ec);
      continue;
    }
    fs::rename(o.tmp, o.path, ec);
    if (ec) throw Error(o.path + ": could not move the finished file into place: " + ec.message());
  }
  mCommitted = true;
  gArmed = 0;
}

void OutputSet::cleanUp() {
  gArmed = 0;
  std::error_code ec;
  for (const Output& o : mOutputs)
    if (o.started) fs::remove(o.tmp, ec);
  for (auto it = mCreatedDirs.rbegin(); it != mCreatedDirs.rend(); ++it) fs::remove(*it, ec);
}

void OutputSet::markWritten(const std::string& path) {
  if (!gOpen) return;
  const std::string key = keyOf(path);
  for (Output& o : gOpen->mOutputs)
    if (o.key == key) o.written = true;
}

}  // namespace grin
