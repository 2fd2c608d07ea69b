#pragma once
// Minimal leveled logging to stderr: "[vloc-extract I 12:00:01] message".
// The level comes from --log-level (see cli.h) or the VLOC_LOG_LEVEL environment variable
// (debug, info, warning, error). Thread-safe: each message is written with one call.

#include <sstream>
#include <string>

namespace vloc {

enum class LogLevel { kDebug = 0, kInfo = 1, kWarning = 2, kError = 3 };

// Parses "debug" | "info" | "warning" | "error"; throws UsageError otherwise.
LogLevel ParseLogLevel(const std::string& name);
void SetLogLevel(LogLevel level);
LogLevel GetLogLevel();
// Name printed in each line; RunStage() sets it to the binary's name.
void SetLogToolName(const std::string& name);
const std::string& LogToolName();

// Streams a message, printed when the object is destroyed.
class LogMessage {
 public:
  explicit LogMessage(LogLevel level);
  ~LogMessage();
  template <typename T>
  LogMessage& operator<<(const T& value) {
    if (enabled_) stream_ << value;
    return *this;
  }

 private:
  LogLevel level_;
  bool enabled_;
  std::ostringstream stream_;
};

}  // namespace vloc

#define VLOC_LOG(level) ::vloc::LogMessage(::vloc::LogLevel::k##level)
