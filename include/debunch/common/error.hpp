// The one exception type the library throws for bad input: its message names the file,
// the key or line, and what is wrong, ready to print as it is.
#pragma once

#include <stdexcept>
#include <string>

namespace debunch {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

}  // namespace debunch
