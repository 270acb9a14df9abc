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

// A run that cannot go on because its world broke one of the model's rules (SUMO let a bus
// miss a stop, the network jammed): not a bad input and not a bug in debunch, but the run
// has no valid result. The message names what happened; the commands exit 3 with it after
// writing the records made so far.
class RunFailed : public std::runtime_error {
 public:
  explicit RunFailed(const std::string& message) : std::runtime_error(message) {}
};

}  // namespace debunch
