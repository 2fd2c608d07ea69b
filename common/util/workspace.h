#pragma once
// Working folders of external tools (COLMAP workspaces): one naming rule and one cleanup.
//
// A workspace is "<root>/vloc-<kind>-<host>-<pid>-<item>" (the item's name with every
// character but letters and digits replaced by '_'): the host and pid say whose it is, so a
// run removes the leftovers of killed runs of its host (RemoveStaleWorkspaces) and never a live
// run's. ScopedWorkspace creates one fresh and removes it on every way out of its scope,
// unless it is to be kept (--keep-workspace).

#include <filesystem>
#include <string>

namespace vloc {

// `name` with every character but ASCII letters and digits replaced by '_'.
std::string SafeFileName(const std::string& name);

// "vloc-<kind>-<host>-<pid>-<SafeFileName(item)>".
std::string WorkspaceName(const std::string& kind, const std::string& item);

// Removes the workspaces of `kind` under `root` whose process (on this host) is gone. Returns
// how many were removed.
int RemoveStaleWorkspaces(const std::filesystem::path& root, const std::string& kind);

class ScopedWorkspace {
 public:
  // Creates <root>/WorkspaceName(kind, item), removing a folder of that name first.
  ScopedWorkspace(const std::filesystem::path& root, const std::string& kind,
                  const std::string& item, bool keep = false);
  ~ScopedWorkspace();
  ScopedWorkspace(const ScopedWorkspace&) = delete;
  ScopedWorkspace& operator=(const ScopedWorkspace&) = delete;

  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
  bool keep_;
};

}  // namespace vloc
