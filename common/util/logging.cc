#include "common/util/logging.h"

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <ctime>

#include "common/util/error.h"

namespace vloc {
namespace {

LogLevel InitialLevel() {
  const char* env = std::getenv("VLOC_LOG_LEVEL");
  if (env == nullptr || *env == '\0') return LogLevel::kInfo;
  try {
    return ParseLogLevel(env);
  } catch (const UsageError&) {
    return LogLevel::kInfo;
  }
}

std::atomic<int> g_level{static_cast<int>(InitialLevel())};
std::string g_tool_name = "vloc";

}  // namespace

LogLevel ParseLogLevel(const std::string& name) {
  if (name == "debug") return LogLevel::kDebug;
  if (name == "info") return LogLevel::kInfo;
  if (name == "warning") return LogLevel::kWarning;
  if (name == "error") return LogLevel::kError;
  throw UsageError("unknown log level '" + name + "' (use debug, info, warning or error)");
}

void SetLogLevel(LogLevel level) { g_level = static_cast<int>(level); }
LogLevel GetLogLevel() { return static_cast<LogLevel>(g_level.load()); }
void SetLogToolName(const std::string& name) { g_tool_name = name; }
const std::string& LogToolName() { return g_tool_name; }

LogMessage::LogMessage(LogLevel level)
    : level_(level), enabled_(static_cast<int>(level) >= g_level.load()) {}

LogMessage::~LogMessage() {
  if (!enabled_) return;
  static const char kLetters[] = {'D', 'I', 'W', 'E'};
  std::time_t now = std::time(nullptr);
  std::tm tm_now{};
  localtime_r(&now, &tm_now);
  char clock[16];
  std::strftime(clock, sizeof(clock), "%H:%M:%S", &tm_now);
  std::string line = "[" + g_tool_name + " " + kLetters[static_cast<int>(level_)] + " " + clock +
                     "] " + stream_.str() + "\n";
  std::fwrite(line.data(), 1, line.size(), stderr);
  std::fflush(stderr);
}

}  // namespace vloc
