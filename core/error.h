#pragma once
// waymark::Error — the one exception type library code throws for bad input or a failed
// operation. Its message is written for a user: it names the file, the field or line,
// and what was expected. The kind lets the CLI pick a documented exit code.
#include <stdexcept>
#include <string>

namespace waymark {

enum class ErrorKind {
  Input = 3,   // a malformed or inconsistent input file (scene, mesh, map, ...)
  Plan = 4,    // the input is well formed but the task is impossible (no path, ...)
  Output = 5,  // an output could not be written
};

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message, ErrorKind kind = ErrorKind::Input)
      : std::runtime_error(message), kind_(kind) {}
  ErrorKind kind() const { return kind_; }

 private:
  ErrorKind kind_;
};

}  // namespace waymark
