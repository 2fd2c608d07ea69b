#include "common/util/atomic_file.h"

#include <cerrno>
#include <cstring>
#include <unistd.h>

#include <atomic>
#include <fstream>
#include <sstream>
#include <system_error>

#include "common/util/error.h"

namespace vloc {
namespace {

std::atomic<unsigned> g_temp_counter{0};

fs::path PrivateTempPath(const fs::path& final_path) {
  const std::string name = "." + final_path.filename().string() + ".tmp." +
                           std::to_string(::getpid()) + "." + std::to_string(g_temp_counter++);
  return final_path.parent_path() / name;
}

}  // namespace

fs::path PartialPath(const fs::path& final_path) {
  return fs::path(final_path.string() + ".partial");
}

AtomicFile::AtomicFile(fs::path final_path, Kind kind)
    : final_path_(std::move(final_path)), kind_(kind) {
  if (final_path_.empty() || final_path_.filename().empty()) {
    throw UsageError("output path '" + final_path_.string() + "' names no file");
  }
  const fs::path parent = final_path_.parent_path();
  if (!parent.empty()) {
    std::error_code ec;
    fs::create_directories(parent, ec);
    if (ec) throw Error("cannot create directory " + parent.string() + ": " + ec.message());
  }
  temp_path_ = kind_ == Kind::kResumable ? PartialPath(final_path_) : PrivateTempPath(final_path_);
}

AtomicFile::~AtomicFile() {
  if (!committed_ && kind_ == Kind::kPrivate) {
    std::error_code ec;
    fs::remove(temp_path_, ec);
  }
}

void AtomicFile::Commit() {
  if (committed_) return;
  std::error_code ec;
  if (!fs::exists(temp_path_, ec)) {
    throw Error("cannot commit " + final_path_.string() + ": temporary " + temp_path_.string() +
                " was not written");
  }
  fs::rename(temp_path_, final_path_, ec);
  if (ec)
    throw Error("cannot rename " + temp_path_.string() + " to " + final_path_.string() + ": " +
                ec.message());
  committed_ = true;
}

void WriteTextFileAtomic(const fs::path& path, const std::function<void(std::ostream&)>& write) {
  AtomicFile file(path);
  {
    errno = 0;
    std::ofstream out(file.temp_path(), std::ios::binary | std::ios::trunc);
    if (!out) throw Error("cannot open " + file.temp_path().string() + " for writing");
    write(out);
    out.flush();
    if (!out) {
      throw Error("write failed for " + path.string() +
                  (errno != 0 ? std::string(": ") + std::strerror(errno) : " (disk full?)"));
    }
  }
  file.Commit();
}

int RemoveStaleTemporaries(const fs::path& dir) {
  int removed = 0;
  std::error_code ec;
  std::vector<fs::path> stale;
  for (auto it = fs::recursive_directory_iterator(dir, ec);
       !ec && it != fs::recursive_directory_iterator(); it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (it->is_regular_file() && name.size() > 1 && name[0] == '.' &&
        name.find(".tmp.") != std::string::npos) {
      stale.push_back(it->path());
    }
  }
  for (const fs::path& p : stale) removed += fs::remove(p, ec) ? 1 : 0;
  return removed;
}

std::string ReadTextFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    std::error_code ec;
    if (!fs::exists(path, ec)) throw Error(path.string() + ": no such file");
    throw Error(path.string() + ": cannot open for reading");
  }
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) throw Error(path.string() + ": read failed");
  return buffer.str();
}

}  // namespace vloc
