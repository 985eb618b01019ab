/// @file error.h
/// @brief The one exception type of the core: a message that names the file and field.
#pragma once

#include <stdexcept>
#include <string>

namespace grin {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace grin
