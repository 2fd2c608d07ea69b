#pragma once
// Micro datasets for in-process stage tests: the tiny synthetic city or building of vloc-synth,
// cut down to a few queries and the database views around them, rendered once per build
// folder and shared by the tests (build/test-data/micro-<scene>; made in a private folder and
// renamed, so parallel tests never see half a dataset).

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <string>

#include "common/geometry/pose.h"
#include "stages/synth/synth.h"

namespace vloc::testing {

// `queries`: the query views kept (record paths, e.g. "query/q0003.jpg"); `radius_m`: database
// views whose camera centre lies this close to a kept query's (in the ground plane) are kept.
inline std::filesystem::path MicroDataset(
    const std::string& scene, const std::set<std::string>& queries, double radius_m,
    synth::DepthFormat depth_format = synth::DepthFormat::kPng) {
  namespace fs = std::filesystem;
  std::string key = "micro-" + scene;
  for (const std::string& q : queries) key += "-" + fs::path(q).stem().string();
  if (depth_format != synth::DepthFormat::kPng)
    key += "-" + NameOf(synth::DepthFormatNames(), depth_format);
  const fs::path root = fs::path(VLOC_BINARY_DIR) / "test-data" /
                        (key + "-" + std::to_string(static_cast<int>(radius_m)) + "m");
  if (fs::exists(root / "synth.done")) return root;
  synth::GeneratedScene generated = synth::GenerateScene(scene, "tiny", 1);
  std::vector<Eigen::Vector3d> centres;
  std::set<std::string> kept_queries;
  for (const synth::View& v : generated.views) {
    if (v.part != synth::ViewPart::kQuery || !queries.count(v.name)) continue;
    kept_queries.insert(v.name);
    centres.push_back(CameraCenter(v.cam_from_world));
  }
  std::vector<synth::View> views;
  for (const synth::View& v : generated.views) {
    bool keep = kept_queries.count(v.name) > 0 && v.part == synth::ViewPart::kQuery;
    if (v.part == synth::ViewPart::kMapping) {
      for (const Eigen::Vector3d& c : centres)
        keep = keep || (CameraCenter(v.cam_from_world) - c).head<2>().norm() <= radius_m;
    }
    if (keep) views.push_back(v);
  }
  generated.views = views;
  synth::SetDepthFormat(&generated, depth_format);
  const fs::path partial = root.string() + ".tmp-" + std::to_string(::getpid());
  fs::remove_all(partial);
  fs::create_directories(partial);
  synth::SynthOptions options;
  options.scene = scene;
  synth::WriteDatasetFiles(partial, generated, options);
  std::vector<const synth::View*> todo;
  for (const synth::View& v : generated.views) todo.push_back(&v);
  synth::RenderViews(partial, generated, todo, 2);
  { std::ofstream(partial / "synth.done") << views.size() << " views\n"; }
  std::error_code ec;
  fs::rename(partial, root, ec);
  if (ec) fs::remove_all(partial);  // another test made it first
  return root;
}

}  // namespace vloc::testing
