/// @file file.h
/// @brief Writing a file whole or not at all: into a temporary beside it, renamed into place.
#pragma once

#include <functional>
#include <string>

namespace grin {

/// Calls `write(tmp)` to write a temporary file in `path`'s folder, then renames it to `path`.
/// If `write` returns false or throws, or the rename fails, the temporary is removed and
/// grin::Error names `path` and `what` ("the PNG file"); an existing `path` is left untouched.
void writeAtomically(const std::string& path, const std::string& what,
                     const std::function<bool(const std::string& tmp)>& write);

/// Writes `text` to `path` with writeAtomically.
void writeTextAtomically(const std::string& path, const std::string& text);

}  // namespace grin
