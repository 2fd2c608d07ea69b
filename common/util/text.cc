#include "common/util/text.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <limits>

#include "common/util/atomic_file.h"
#include "common/util/error.h"

namespace vloc {

std::string Trim(const std::string& text) {
  const char* kSpace = " \t\r\n";
  const size_t begin = text.find_first_not_of(kSpace);
  if (begin == std::string::npos) return "";
  const size_t end = text.find_last_not_of(kSpace);
  return text.substr(begin, end - begin + 1);
}

std::vector<std::string> SplitCsv(const std::string& line) {
  std::vector<std::string> fields;
  size_t start = 0;
  while (true) {
    const size_t comma = line.find(',', start);
    fields.push_back(Trim(line.substr(start, comma - start)));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return fields;
}

std::vector<std::string> SplitWhitespace(const std::string& line) {
  std::vector<std::string> fields;
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) ++i;
    size_t j = i;
    while (j < line.size() && line[j] != ' ' && line[j] != '\t' && line[j] != '\r') ++j;
    if (j > i) fields.push_back(line.substr(i, j - i));
    i = j;
  }
  return fields;
}

bool StartsWith(const std::string& text, const std::string& prefix) {
  return text.compare(0, prefix.size(), prefix) == 0;
}

LineReader::LineReader(const std::filesystem::path& path)
    : path_(path.string()), content_(ReadTextFile(path)) {}

bool LineReader::Next(std::string* line) {
  if (offset_ >= content_.size()) return false;
  size_t end = content_.find('\n', offset_);
  if (end == std::string::npos) end = content_.size();
  *line = content_.substr(offset_, end - offset_);
  if (!line->empty() && line->back() == '\r') line->pop_back();
  offset_ = end + 1;
  ++line_number_;
  return true;
}

bool LineReader::NextData(std::string* line) {
  while (Next(line)) {
    const std::string trimmed = Trim(*line);
    if (!trimmed.empty() && trimmed[0] != '#') return true;
  }
  return false;
}

void LineReader::Fail(const std::string& what) const {
  throw FormatError(path_, line_number_, what);
}

double LineReader::ParseDouble(const std::string& text, const char* what) const {
  errno = 0;
  char* end = nullptr;
  const double value = std::strtod(text.c_str(), &end);
  if (text.empty() || end != text.c_str() + text.size() || errno == ERANGE ||
      !std::isfinite(value)) {
    Fail(std::string(what) + ": '" + text + "' is not a finite number");
  }
  return value;
}

int64_t LineReader::ParseInt(const std::string& text, const char* what) const {
  errno = 0;
  char* end = nullptr;
  const long long value = std::strtoll(text.c_str(), &end, 10);
  if (text.empty() || end != text.c_str() + text.size() || errno == ERANGE) {
    Fail(std::string(what) + ": '" + text + "' is not an integer");
  }
  return value;
}

uint64_t LineReader::ParseUint64(const std::string& text, const char* what) const {
  char* end = nullptr;
  errno = 0;
  const unsigned long long value = std::strtoull(text.c_str(), &end, 10);
  if (text.empty() || text[0] == '-' || text[0] == '+' || end != text.c_str() + text.size() ||
      errno == ERANGE) {
    Fail(std::string(what) + ": '" + text + "' is not an unsigned 64-bit integer");
  }
  return static_cast<uint64_t>(value);
}

uint32_t LineReader::ParseUint32(const std::string& text, const char* what) const {
  const int64_t value = ParseInt(text, what);
  if (value < 0 || value > std::numeric_limits<uint32_t>::max()) {
    Fail(std::string(what) + ": '" + text + "' is not an unsigned 32-bit integer");
  }
  return static_cast<uint32_t>(value);
}

}  // namespace vloc

#include <charconv>

namespace vloc {
std::string FormatDouble(double value) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  return std::string(buffer, result.ptr);
}
}  // namespace vloc
