#pragma once
// Line-oriented text parsing shared by every text format (kapture, pairs, poses, COLMAP):
// field splitting and number parsing that report the file and 1-based line on error.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace vloc {

std::string Trim(const std::string& text);
// "a, b ,c" -> {"a", "b", "c"}: kapture's CSV (spaces around commas ignored, no quoting).
std::vector<std::string> SplitCsv(const std::string& line);
// Splits on runs of spaces and tabs.
std::vector<std::string> SplitWhitespace(const std::string& line);
bool StartsWith(const std::string& text, const std::string& prefix);

// A text file read whole, iterated line by line with line numbers.
class LineReader {
 public:
  explicit LineReader(const std::filesystem::path& path);  // throws Error if unreadable
  // Next line (without '\n' or '\r'); false at the end.
  bool Next(std::string* line);
  // Next line that is neither blank nor a '#' comment.
  bool NextData(std::string* line);
  size_t line_number() const { return line_number_; }
  const std::string& path() const { return path_; }

  // Number parsing that throws FormatError(path, line, "<what>: '<text>' is not ...").
  double ParseDouble(const std::string& text, const char* what) const;
  int64_t ParseInt(const std::string& text, const char* what) const;
  uint32_t ParseUint32(const std::string& text, const char* what) const;
  // 0 .. 2^64-1 (kapture timestamps in microseconds or nanoseconds need 64 bits).
  uint64_t ParseUint64(const std::string& text, const char* what) const;
  // Throws FormatError at the current line.
  [[noreturn]] void Fail(const std::string& what) const;

 private:
  std::string path_;
  std::string content_;
  size_t offset_ = 0;
  size_t line_number_ = 0;
};

}  // namespace vloc

namespace vloc {
// Shortest text that reads back to the same double ("0.1", "1e-05", "2435.38").
std::string FormatDouble(double value);
}  // namespace vloc
