#pragma once
// One error policy for every vloc tool (docs/FORMATS.md, "Errors"):
//   exit 0  success;
//   exit 1  runtime failure: I/O, corrupt or unsupported artifact, algorithm failure (Error);
//   exit 2  usage or configuration error: bad flags, inconsistent options (UsageError).
// Library code throws; a stage's main() lets RunStage() turn the exception into one line
// "vloc-<stage>: error: <what>" on stderr and the exit code. Per-query failures are not
// exceptions: stages record a fallback for that query and go on.

#include <cstddef>
#include <stdexcept>
#include <string>

namespace vloc {

enum ExitCode : int { kExitOk = 0, kExitRuntimeError = 1, kExitUsageError = 2 };

// A runtime failure (exit code 1).
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

// Bad command line or configuration (exit code 2).
class UsageError : public Error {
 public:
  explicit UsageError(const std::string& what) : Error(what) {}
};

// A file that exists but cannot be understood: malformed line, wrong format name, unknown
// version, truncated binary. The message names the file and, for text, the 1-based line.
class FormatError : public Error {
 public:
  FormatError(const std::string& path, const std::string& what);
  FormatError(const std::string& path, size_t line, const std::string& what);
};

// Throws UsageError(message) unless condition holds. For option checks.
void CheckOption(bool condition, const std::string& message);

}  // namespace vloc
