#include "common/util/workspace.h"

#include <cerrno>
#include <csignal>
#include <unistd.h>

#include <cctype>

namespace vloc {
namespace {

namespace fs = std::filesystem;

std::string HostTag() {
  char host[256] = {0};
  if (gethostname(host, sizeof(host) - 1) != 0) return "host";
  return SafeFileName(host);
}

}  // namespace

std::string SafeFileName(const std::string& name) {
  std::string out;
  for (char ch : name) out += std::isalnum(static_cast<unsigned char>(ch)) ? ch : '_';
  return out;
}

std::string WorkspaceName(const std::string& kind, const std::string& item) {
  return "vloc-" + kind + "-" + HostTag() + "-" + std::to_string(getpid()) + "-" +
         SafeFileName(item);
}

int RemoveStaleWorkspaces(const fs::path& root, const std::string& kind) {
  const std::string prefix = "vloc-" + kind + "-" + HostTag() + "-";
  int removed = 0;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(root, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind(prefix, 0) != 0 || !entry.is_directory(ec)) continue;
    const std::string rest = name.substr(prefix.size());
    const size_t dash = rest.find('-');
    if (dash == std::string::npos || dash == 0) continue;
    pid_t pid = 0;
    try {
      pid = static_cast<pid_t>(std::stol(rest.substr(0, dash)));
    } catch (const std::exception&) {
      continue;
    }
    if (pid == getpid() || kill(pid, 0) == 0 || errno != ESRCH) continue;
    fs::remove_all(entry.path(), ec);
    if (!ec) ++removed;
  }
  return removed;
}

ScopedWorkspace::ScopedWorkspace(const fs::path& root, const std::string& kind,
                                 const std::string& item, bool keep)
    : path_(root / WorkspaceName(kind, item)), keep_(keep) {
  fs::remove_all(path_);
  fs::create_directories(path_);
}

ScopedWorkspace::~ScopedWorkspace() {
  std::error_code ec;
  if (!keep_) fs::remove_all(path_, ec);
}

}  // namespace vloc
