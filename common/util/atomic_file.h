#pragma once
// Atomic outputs (docs/ARCHITECTURE.md, "Atomic outputs"): a file that exists under its final name
// is complete. Writers write to a temporary sibling and rename it over the final name on Commit();
// if the writer throws or the process dies first, the final name is untouched.
//
// Two kinds of temporary:
//  - private (default): "<dir>/.<name>.tmp.<pid>.<n>", removed by the destructor unless
//    committed, so a failed writer leaves nothing behind;
//  - resumable: "<final>.partial", kept when not committed, so a killed stage can reopen it
//    and skip the items already written (see docs/ARCHITECTURE.md, "Resume").

#include <filesystem>
#include <functional>
#include <ostream>
#include <string>

namespace vloc {

namespace fs = std::filesystem;

// The resumable temporary name of an output: "<final>.partial".
fs::path PartialPath(const fs::path& final_path);

class AtomicFile {
 public:
  enum class Kind { kPrivate, kResumable };
  explicit AtomicFile(fs::path final_path, Kind kind = Kind::kPrivate);
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  ~AtomicFile();

  const fs::path& final_path() const { return final_path_; }
  // Where the writer writes. Its parent directory exists.
  const fs::path& temp_path() const { return temp_path_; }
  // Renames the temporary over the final name. Throws Error if the temporary is missing.
  void Commit();
  bool committed() const { return committed_; }

 private:
  fs::path final_path_;
  fs::path temp_path_;
  Kind kind_;
  bool committed_ = false;
};

// Writes a text file atomically: `write` fills the stream; on any exception nothing appears
// under `path` and the exception propagates. Stream failures (disk full) throw Error.
void WriteTextFileAtomic(const fs::path& path, const std::function<void(std::ostream&)>& write);

// Deletes private temporaries (".<name>.tmp.<pid>.<n>") below `dir`, as left by a writer
// that was killed. Call only when no writer is running there. Returns how many were removed.
int RemoveStaleTemporaries(const fs::path& dir);

// Reads a whole file; throws Error naming the file if it cannot be read.
std::string ReadTextFile(const fs::path& path);

}  // namespace vloc
