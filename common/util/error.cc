#include "common/util/error.h"

namespace vloc {

FormatError::FormatError(const std::string& path, const std::string& what)
    : Error(path + ": " + what) {}

FormatError::FormatError(const std::string& path, size_t line, const std::string& what)
    : Error(path + ":" + std::to_string(line) + ": " + what) {}

void CheckOption(bool condition, const std::string& message) {
  if (!condition) throw UsageError(message);
}

}  // namespace vloc
