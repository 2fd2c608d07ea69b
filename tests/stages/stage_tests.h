#pragma once
// What the in-process stage tests share (tests/stages/*.cc): a stage run from its flags as its
// main.cc runs it, the presets of configs/, pose-file helpers, and the Chain (a micro dataset
// and its run folder) whose artifacts the checks of one chain pass along.
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/geometry/pose.h"
#include "common/io/kapture.h"
#include "common/io/text_artifacts.h"
#include "common/util/cli.h"
#include "stages/extract/extract.h"
#include "tests/support/micro_dataset.h"
#include "tests/support/temp_dir.h"

namespace vloc::stage_tests {

namespace fs = std::filesystem;
using testing::MicroDataset;
using testing::TempDir;

inline std::string Preset(const std::string& stage, const std::string& name) {
  return (fs::path(VLOC_SOURCE_DIR) / "configs" / stage / (name + ".toml")).string();
}

// A stage's options from its flags, as its main.cc parses them; `resolved` for provenance.
template <typename Options>
Options Parse(void (*add)(CLI::App&, Options*), std::vector<std::string> args,
              nlohmann::json* resolved) {
  Options options;
  auto app = MakeStageApp("vloc-test", "in-process stage test");
  add(*app, &options);
  std::vector<const char*> argv = {"vloc-test"};
  for (const std::string& a : args) argv.push_back(a.c_str());
  app->parse(static_cast<int>(argv.size()), argv.data());
  options.Check();
  *resolved = ResolvedOptions(*app);
  return options;
}

// Parses and runs; returns the exit code.
template <typename Options, typename Run>
int RunWith(void (*add)(CLI::App&, Options*), Run run, const std::vector<std::string>& args) {
  nlohmann::json resolved;
  Options options = Parse(add, args, &resolved);
  return run(options, resolved);
}

inline int Extract(const std::vector<std::string>& args) {
  return RunWith(AddExtractOptions, RunExtract, args);
}

// A poses file as a map from image name to cam_from_world.
inline std::map<std::string, Rigid3d> PosesByName(const fs::path& path) {
  std::map<std::string, Rigid3d> poses;
  for (const NamedPose& p : ReadPoses(path)) poses[p.name] = p.cam_from_world;
  return poses;
}

inline std::set<std::string> Names(const std::vector<NamedPose>& poses) {
  std::set<std::string> out;
  for (const NamedPose& p : poses) out.insert(p.name);
  return out;
}

inline std::set<std::string> QueryNames(const fs::path& dataset) {
  const KaptureDataset read = ReadKaptureDataset(dataset);
  std::set<std::string> out;
  for (const KaptureRecord& r : read.query->records_camera) out.insert(r.path);
  return out;
}

// A chain's micro dataset and run folder.
struct Chain {
  fs::path data;
  std::string dataset;
  std::set<std::string> queries;
  TempDir dir;

  explicit Chain(fs::path micro)
      : data(std::move(micro)), dataset(data.string()), queries(QueryNames(data)) {}
  std::string out(const std::string& name) const { return (dir.path() / name).string(); }
};

}  // namespace vloc::stage_tests
