// The outdoor chain's local reconstruction, checked in process (the checks that
// tests/stages/stages_test.cc's OutdoorChain runs after rerank): vloc-local-reconstruct's SfM
// variants (P3P and COLMAP registration, the street presets, the view-synthesis retry, GPS-noisy
// database poses), vloc-geo-register on their models, and the 3D-structure baseline (the global
// model of vloc-triangulate, --variant global and its saved index).
#include "tests/stages/local_reconstruct_checks.h"

#include <algorithm>
#include <fstream>

#include <gtest/gtest.h>

#include "common/eval/pose_eval.h"
#include "common/io/features_h5.h"
#include "common/io/format.h"
#include "common/io/kapture.h"
#include "common/io/provenance.h"
#include "common/io/text_artifacts.h"
#include "common/localize/global_model.h"
#include "common/util/error.h"
#include "common/util/random.h"
#include "stages/evaluate/evaluate.h"
#include "stages/geo_register/geo_register.h"
#include "stages/local_reconstruct/local_reconstruct.h"
#include "stages/merge/merge.h"
#include "stages/triangulate/triangulate.h"

namespace vloc::stage_tests {
namespace {

// vloc-local-reconstruct with a preset on the chain's re-ranked shortlist and (unless
// `with_matches` is false) its verified matches; the database features are the chain's file
// `database_features`.
int LocalReconstruct(const Chain& c, const std::string& preset, const std::string& output,
                     const std::vector<std::string>& extra, const std::string& dataset = "",
                     const std::string& database_features = "sift-mapping.h5",
                     bool with_matches = true) {
  std::vector<std::string> args = {"--config",
                                   Preset("local-reconstruct", preset),
                                   "--dataset",
                                   dataset.empty() ? c.dataset : dataset,
                                   "--pairs",
                                   c.out("rerank.txt"),
                                   "--query-features",
                                   c.out("sift-query.h5"),
                                   "--database-features",
                                   c.out(database_features),
                                   "--anchor-poses",
                                   c.out("rerank.sr.txt"),
                                   "--workspace-root",
                                   c.dir.path().string(),
                                   "-o",
                                   c.out(output)};
  if (with_matches) args.insert(args.end(), {"--matches", c.out("rerank.matches.h5")});
  args.insert(args.end(), extra.begin(), extra.end());
  return RunWith(AddLocalReconstructOptions, RunLocalReconstruct, args);
}

}  // namespace

void CheckLocalReconstructAndGeoRegister(const Chain& c) {
  // local-reconstruct (sfm-init) and geo-register: a record and a pose per query.
  ASSERT_EQ(RunWith(AddLocalReconstructOptions, RunLocalReconstruct,
                    {"--config", Preset("local-reconstruct", "sfm-init"), "--dataset", c.dataset,
                     "--pairs", c.out("rerank.txt"), "--query-features", c.out("sift-query.h5"),
                     "--database-features", c.out("sift-mapping.h5"), "--matches",
                     c.out("rerank.matches.h5"), "--anchor-poses", c.out("rerank.sr.txt"),
                     "--workspace-root", c.dir.path().string(), "-o", c.out("lr.jsonl")}),
            0);
  const std::vector<nlohmann::json> models = ReadJsonLines(c.out("lr.jsonl"), kLocalModelsFormat);
  ASSERT_EQ(models.size(), 3u);
  int registered = 0;
  std::string statuses;
  for (const nlohmann::json& m : models) {
    registered += m.at("status") == "registered";
    statuses += m.at("name").get<std::string>() + ": " + m.at("status").get<std::string>() + " " +
                m.value("message", "") + " (" + std::to_string(m.value("images_selected", 0)) +
                " images, " + std::to_string(m.value("query_pairs_verified", 0)) +
                " query pairs); ";
  }
  EXPECT_GE(registered, 1) << statuses;
  ASSERT_EQ(RunWith(AddGeoRegisterOptions, RunGeoRegister,
                    {"--config", Preset("geo-register", "5dof"), "--models", c.out("lr.jsonl"),
                     "--dataset", c.dataset, "--fallback-poses", c.out("rerank.sr.txt"), "-o",
                     c.out("poses.txt")}),
            0);
  EXPECT_EQ(Names(ReadPoses(c.out("poses.txt"))), c.queries);
}

// The query's registration by vloc's P3P (the sfm-init preset) or by COLMAP (sfm-init-colmap),
// and geo-registration of models from
// scratch (sfm) by 5dof (known orientations, then the upright prior), 7dof and COLMAP's
// aligner: every pose from a local model within 5 m and 10 degrees of the truth, one of the
// aligner's (the micro city's local models are thin: 2-20 images, tens of points; SR poses are
// 7 m, 24 deg off).
void CheckP3pRegistrarAndGeoRegistration(const Chain& c) {
  const std::map<std::string, Rigid3d> truth = PosesByName(c.data / "ground_truth/query_poses.txt");
  auto local_reconstruct = [&](const std::string& preset, std::vector<std::string> extra,
                               const std::string& output) {
    ASSERT_EQ(LocalReconstruct(c, preset, output, extra), 0);
  };
  // The sfm-init preset's registrar is P3P (lr.jsonl, CheckLocalReconstructAndGeoRegister);
  // sfm-init-colmap's is image_registrator.
  ASSERT_NO_FATAL_FAILURE(local_reconstruct("sfm-init-colmap", {}, "lr-colmap.jsonl"));
  for (const auto& [file, registrar] :
       {std::pair<std::string, std::string>{"lr.jsonl", "p3p"}, {"lr-colmap.jsonl", "colmap"}}) {
    int registered = 0;
    for (const nlohmann::json& m : ReadJsonLines(c.out(file), kLocalModelsFormat)) {
      if (m.at("status") != "registered") continue;
      EXPECT_EQ(m.at("registered_by"), registrar);
      EXPECT_EQ(m.contains("pnp"), registrar == "p3p");
      if (registrar == "p3p") EXPECT_GE(m.at("pnp").at("inliers").get<int>(), 12);
      ++registered;
      if (registrar != "p3p") continue;  // image_registrator puts one 18 deg off here
      const Rigid3d pose = PoseFromJson(m.at("query").at("cam_from_frame"));
      EXPECT_LT(PositionError(truth.at(m.at("name")), pose), 5.0) << m.dump();
      EXPECT_LT(RotationErrorDeg(truth.at(m.at("name")), pose), 10.0) << m.dump();
    }
    EXPECT_GE(registered, 1) << registrar;
  }

  // The street presets: every mapper run records its attempts (COLMAP's settings first, the
  // relaxed ones only after an attempt without the query's model); sfm-init-fallback's records
  // reconstructed from scratch are in the model frame.
  ASSERT_NO_FATAL_FAILURE(local_reconstruct("sfm-forward", {}, "lr-forward.jsonl"));
  ASSERT_NO_FATAL_FAILURE(local_reconstruct("sfm-init-fallback", {}, "lr-fallback.jsonl"));
  int attempted = 0;
  for (const char* file : {"lr-forward.jsonl", "lr-fallback.jsonl"}) {
    for (const nlohmann::json& m : ReadJsonLines(c.out(file), kLocalModelsFormat)) {
      const bool fallback = m.value("fallback", "") == "sfm";
      if (std::string(file) == "lr-fallback.jsonl" && m.at("status") == "registered")
        EXPECT_EQ(m.at("frame"), fallback ? "model" : "world") << m.dump();
      if (!m.contains("mapper_attempts")) continue;
      ++attempted;
      const nlohmann::json& attempts = m.at("mapper_attempts");
      ASSERT_GE(attempts.size(), 1u) << m.dump();
      EXPECT_LE(attempts.size(), 3u);
      EXPECT_EQ(attempts[0].at("init"), "16/100/0.95");
      for (size_t k = 0; k + 1 < attempts.size(); ++k) EXPECT_NE(attempts[k].at("status"), "ok");
      if (m.at("status") == "registered") EXPECT_EQ(attempts.back().at("status"), "ok");
    }
  }
  EXPECT_GE(attempted, 1);

  ASSERT_NO_FATAL_FAILURE(local_reconstruct("sfm", {}, "lr-sfm.jsonl"));
  const std::vector<std::pair<std::string, std::vector<std::string>>> registrations = {
      {"5dof", {}}, {"5dof", {"--gravity", "upright"}}, {"7dof", {}}, {"colmap", {}}};
  for (const auto& [preset, extra] : registrations) {
    std::vector<std::string> args = {"--config",
                                     Preset("geo-register", preset),
                                     "--models",
                                     c.out("lr-sfm.jsonl"),
                                     "--dataset",
                                     c.dataset,
                                     "--fallback-poses",
                                     c.out("rerank.sr.txt"),
                                     "-o",
                                     c.out("geo-" + preset + ".txt"),
                                     "--details",
                                     c.out("geo-" + preset + ".jsonl")};
    args.insert(args.end(), extra.begin(), extra.end());
    ASSERT_EQ(RunWith(AddGeoRegisterOptions, RunGeoRegister, args), 0);
    const std::map<std::string, Rigid3d> poses = PosesByName(c.out("geo-" + preset + ".txt"));
    int from_models = 0, accurate = 0;
    for (const nlohmann::json& d :
         ReadJsonLines(c.out("geo-" + preset + ".jsonl"), kQueryDetailsFormat)) {
      if (d.at("source") != "local_model") continue;
      const std::string name = d.at("name");
      const bool ok = PositionError(truth.at(name), poses.at(name)) < 5.0 &&
                      RotationErrorDeg(truth.at(name), poses.at(name)) < 10.0;
      accurate += ok;
      // vloc's registrations: every pose; COLMAP's aligner (the peer baseline, which rolls thin
      // models about their camera line: docs/OUTDOOR.md) at least one.
      if (preset != "colmap") EXPECT_TRUE(ok) << preset << " " << d.dump();
      if (preset == "5dof")
        EXPECT_EQ(d.value("gravity_source", ""),
                  extra.empty() ? "database_orientations" : "upright_prior");
      ++from_models;
    }
    if (preset == "colmap") EXPECT_GE(accurate, 1) << "model_aligner: " << from_models;
    if (preset == "5dof") EXPECT_GE(from_models, 1) << "5dof registered no model";
  }
}

// --view-synthesis-features: a query that registers with none of --database-features is
// reconstructed again with the other features. Here the first features are starved (20
// keypoints per database image, so no query registers) and the retry gets the full SIFT file
// (the mechanism does not depend on the features being chunklets). Matches made from other
// features are refused.
void CheckViewSynthesisRetry(const Chain& c) {
  {
    const H5File full = OpenFeatureFile(c.out("sift-mapping.h5"), kLocalFeaturesFormat);
    H5File starved =
        OpenFeatureFile(c.out("starved-mapping.h5"), kLocalFeaturesFormat, H5File::Mode::kCreate);
    for (const std::string& name : ListLocalFeatureImages(full)) {
      LocalFeatures f = ReadLocalFeatures(full, name);
      const int k = std::min(20, f.size());
      f.keypoints = f.keypoints.topRows(k).eval();
      f.descriptors = f.descriptors.leftCols(k).eval();
      if (f.scores.size()) f.scores = f.scores.head(k).eval();
      if (f.scales.size()) f.scales = f.scales.head(k).eval();
      if (f.orientations.size()) f.orientations = f.orientations.head(k).eval();
      WriteLocalFeatures(starved, name, f);
    }
  }
  auto starved = [&](const std::string& output, const std::vector<std::string>& extra,
                     bool with_matches = false) {
    return LocalReconstruct(c, "sfm-init-gps-vs", output, extra, "", "starved-mapping.h5",
                            with_matches);
  };
  ASSERT_EQ(starved("lr-starved.jsonl", {}), 0);
  for (const nlohmann::json& m : ReadJsonLines(c.out("lr-starved.jsonl"), kLocalModelsFormat))
    EXPECT_NE(m.at("status"), "registered") << m.dump();
  const std::vector<std::string> with_retry = {"--view-synthesis-features",
                                               c.out("sift-mapping.h5")};
  ASSERT_EQ(starved("lr-retried.jsonl", with_retry), 0);
  int registered = 0;
  for (const nlohmann::json& m : ReadJsonLines(c.out("lr-retried.jsonl"), kLocalModelsFormat)) {
    if (m.at("status") == "too_few_images") continue;
    ASSERT_TRUE(m.contains("view_synthesis")) << m.dump();
    const nlohmann::json& retry = m.at("view_synthesis");
    EXPECT_NE(retry.at("first_status"), "registered");
    EXPECT_EQ(m.at("status"),
              retry.at("status") == "registered" ? "registered" : retry.at("first_status"));
    EXPECT_NEAR(m.at("seconds").at("total").get<double>(),
                retry.at("first_seconds").get<double>() + retry.at("seconds").get<double>(), 1e-6);
    registered += m.at("status") == "registered";
  }
  EXPECT_GE(registered, 1);
  const nlohmann::json prov = ReadProvenance(ProvenancePath(c.out("lr-retried.jsonl")));
  EXPECT_EQ(prov.at("counts").at("view_synthesis_registered").get<int>(), registered);

  // Bad input: rerank's matches index the full features, not the starved ones; the retry
  // option belongs to the SfM variants.
  EXPECT_THROW(starved("lr-mismatched.jsonl", with_retry, true), FormatError);
  std::vector<std::string> rgbd = with_retry;
  rgbd.insert(rgbd.end(), {"--variant", "rgbd"});
  EXPECT_THROW(starved("lr-mismatched.jsonl", rgbd, true), UsageError);
}

// SfM init. on GPS-noisy database poses: the poses fixed against adjusted (sfm-init-gps).
void CheckNoisyDatabasePoses(const Chain& c) {
  const std::map<std::string, Rigid3d> truth = PosesByName(c.data / "ground_truth/query_poses.txt");
  // GPS-noisy database poses (each database trajectory moved by 2 m and turned by 1 deg per
  // axis, sigma): SfM init. with the poses fixed (sfm-init) against SfM init. adjusting them
  // under priors at the geotags (sfm-init-gps). The adjustment is recorded and ends within a
  // pixel; its models stay in the world frame; it registers more queries within the geotags'
  // noise level (8 m, 10 deg) than the fixed poses do (measured: 3 of 3 at 2-6 m against none
  // registered), and at least one. Only the sensors files are rewritten; images and queries
  // are the micro city's (links).
  const fs::path noisy = c.dir.path() / "noisy-dataset";
  {
    Kapture noisy_mapping = ReadKapture(c.data / "mapping");
    Random rng(11);
    for (auto& [key, pose] : noisy_mapping.trajectories) {
      const Eigen::Quaterniond turn(
          Eigen::AngleAxisd(rng.Normal(0, 1) * M_PI / 180, Eigen::Vector3d::UnitX()) *
          Eigen::AngleAxisd(rng.Normal(0, 1) * M_PI / 180, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(rng.Normal(0, 1) * M_PI / 180, Eigen::Vector3d::UnitZ()));
      const Eigen::Vector3d offset(rng.Normal(0, 2), rng.Normal(0, 2), rng.Normal(0, 1));
      pose = CamFromWorldFromCenter(pose.rotation * turn, CameraCenter(pose) + offset);
    }
    WriteKapture(noisy / "mapping", noisy_mapping);
    fs::create_directory_symlink(fs::absolute(c.data / "mapping" / "sensors" / "records_data"),
                                 noisy / "mapping" / "sensors" / "records_data");
    fs::create_directory_symlink(fs::absolute(c.data / "query"), noisy / "query");
    fs::copy_file(c.data / "geo_origin.json", noisy / "geo_origin.json");
  }
  std::map<std::string, int> accurate;
  for (const std::string preset : {"sfm-init", "sfm-init-gps"}) {
    ASSERT_EQ(LocalReconstruct(c, preset, "lr-noisy-" + preset + ".jsonl", {}, noisy.string()), 0);
    int adjusted = 0;
    for (const nlohmann::json& m :
         ReadJsonLines(c.out("lr-noisy-" + preset + ".jsonl"), kLocalModelsFormat)) {
      if (m.contains("pose_prior_ba") && m.at("pose_prior_ba").at("ok").get<bool>()) {
        ++adjusted;
        EXPECT_LT(m.at("pose_prior_ba").at("rms_after_px").get<double>(), 1.0) << m.dump();
      }
      if (m.at("status") != "registered" || m.value("fallback", "") == "sfm") continue;
      EXPECT_EQ(m.at("frame"), "world");
      const Rigid3d pose = PoseFromJson(m.at("query").at("cam_from_frame"));
      accurate[preset] += PositionError(truth.at(m.at("name")), pose) < 8.0 &&
                          RotationErrorDeg(truth.at(m.at("name")), pose) < 10.0;
    }
    if (preset == "sfm-init-gps") EXPECT_GE(adjusted, 1);
  }
  EXPECT_GT(accurate["sfm-init-gps"], accurate["sfm-init"])
      << "fixed " << accurate["sfm-init"] << ", adjusted " << accurate["sfm-init-gps"];
}

// 5dof's gravity from accelerometer records (needs lr-sfm.jsonl of
// CheckP3pRegistrarAndGeoRegistration).
void CheckAccelerometerGravity(const Chain& c) {
  const std::map<std::string, Rigid3d> truth = PosesByName(c.data / "ground_truth/query_poses.txt");
  // A database with positions from GNSS only (no trajectories, so no known orientation) and a
  // phone accelerometer per rig (kapture records_accelerometer.txt): 5dof takes gravity from
  // the accelerometer and is as accurate; --gravity known has none and falls back to 7DoF,
  // saying so. geo-register reads the sensors files only, so they alone are copied.
  const fs::path accel_dataset = c.dir.path() / "accel-dataset";
  Kapture mapping = ReadKapture(c.data / "mapping");
  for (const KaptureRecord& r : mapping.records_camera) {
    const Rigid3d pose = *mapping.SensorFromWorld(r.timestamp, r.device_id);
    const std::string rig = mapping.RigOf(r.device_id);
    ASSERT_FALSE(rig.empty()) << r.path;
    mapping.rigs[rig]["accelerometer"] = Rigid3d();
    const Eigen::Vector3d reading = pose.rotation * Eigen::Vector3d(0, 0, 9.81);
    mapping.records_accelerometer.push_back(
        {r.timestamp, "accelerometer", reading.x(), reading.y(), reading.z()});
  }
  mapping.sensors["accelerometer"] = {"accelerometer", "",          "accelerometer", {},
                                      std::nullopt,    std::nullopt};
  mapping.trajectories.clear();
  WriteKapture(accel_dataset / "mapping", mapping);
  fs::copy_file(c.data / "geo_origin.json", accel_dataset / "geo_origin.json");
  for (const char* gravity : {"auto", "known"}) {
    const std::string out = c.out(std::string("geo-accel-") + gravity + ".txt");
    ASSERT_EQ(
        RunWith(AddGeoRegisterOptions, RunGeoRegister,
                {"--config", Preset("geo-register", "5dof"), "--models", c.out("lr-sfm.jsonl"),
                 "--dataset", accel_dataset.string(), "--fallback-poses", c.out("rerank.sr.txt"),
                 "--gravity", gravity, "-o", out, "--details", out + ".jsonl"}),
        0);
    const std::map<std::string, Rigid3d> poses = PosesByName(out);
    int from_models = 0;
    for (const nlohmann::json& d : ReadJsonLines(out + ".jsonl", kQueryDetailsFormat)) {
      if (d.at("source") != "local_model") continue;
      ++from_models;
      const std::string name = d.at("name");
      if (std::string(gravity) == "auto") {
        EXPECT_EQ(d.value("gravity_source", ""), "accelerometer") << d.dump();
        EXPECT_LT(PositionError(truth.at(name), poses.at(name)), 5.0) << d.dump();
        EXPECT_LT(RotationErrorDeg(truth.at(name), poses.at(name)), 10.0) << d.dump();
      } else {
        EXPECT_EQ(d.value("registration", ""), "7dof") << d.dump();
      }
    }
    if (std::string(gravity) == "auto") EXPECT_GE(from_models, 1);
  }
}

// The 3D-structure baseline: vloc-triangulate builds the global model (one tile, and two
// tiles as two shards merged by vloc-merge; a rerun resumes), local-reconstruct --variant global
// localizes against it (3d-direct, 3d-retrieval, 3d-retrieval-desc: every registered query
// within 5 m / 10 deg, at least one each), geo-register keeps every query; a database without
// poses, --model with another variant and a corrupt model are refused.
void CheckGlobalModel(const Chain& c) {
  auto triangulate = [&](std::vector<std::string> extra) {
    std::vector<std::string> args = {
        "--config",   Preset("triangulate", "tiny"), "--dataset",        c.dataset,
        "--features", c.out("sift-mapping.h5"),      "--workspace-root", c.dir.path().string()};
    args.insert(args.end(), extra.begin(), extra.end());
    return RunWith(AddTriangulateOptions, RunTriangulate, args);
  };
  ASSERT_EQ(triangulate({"-o", c.out("global-model.h5")}), 0);
  std::vector<ModelTileInfo> tiles;
  const ModelPoints model = ReadGlobalModel(c.out("global-model.h5"), &tiles);
  ASSERT_EQ(tiles.size(), 1u);
  EXPECT_EQ(tiles[0].status, "ok") << tiles[0].message;
  EXPECT_GT(model.size(), 50);
  const nlohmann::json prov = ReadProvenance(ProvenancePath(c.out("global-model.h5")));
  EXPECT_EQ(prov.at("counts").at("points").get<int>(), model.size()) << prov.dump();
  // A rerun finds its tile done.
  ASSERT_EQ(triangulate({"-o", c.out("global-model.h5")}), 0);
  EXPECT_EQ(ReadProvenance(ProvenancePath(c.out("global-model.h5")))
                .at("counts")
                .at("tiles_computed")
                .get<int>(),
            0);
  // Tiles of 15 m as two shards, merged: several tiles, each once, every one with points.
  for (const std::string shard : {"0/2", "1/2"})
    ASSERT_EQ(triangulate({"--tile-size-m", "15", "--shard", shard, "-o", c.out("tiled.h5")}), 0);
  ASSERT_EQ(RunWith(AddMergeOptions, RunMerge, {"-o", c.out("tiled.h5"), "--shards", "2"}), 0);
  tiles.clear();
  const ModelPoints tiled = ReadGlobalModel(c.out("tiled.h5"), &tiles);
  EXPECT_GE(tiles.size(), 2u);
  EXPECT_GT(tiled.size(), model.size() / 2);

  const std::map<std::string, Rigid3d> truth = PosesByName(c.data / "ground_truth/query_poses.txt");
  auto localize = [&](const std::string& preset, std::vector<std::string> extra) {
    return LocalReconstruct(c, preset, "lr-" + preset + ".jsonl", extra);
  };
  for (const std::string preset : {"3d-direct", "3d-retrieval", "3d-retrieval-desc"}) {
    ASSERT_EQ(localize(preset, {"--model", c.out("global-model.h5")}), 0);
    int registered = 0;
    for (const nlohmann::json& m :
         ReadJsonLines(c.out("lr-" + preset + ".jsonl"), kLocalModelsFormat)) {
      EXPECT_EQ(m.at("variant"), "global");
      EXPECT_EQ(m.at("scope"), preset == "3d-direct" ? "all" : "top-20");
      EXPECT_EQ(m.at("matching"), preset == "3d-retrieval" ? "image-matches" : "descriptors");
      if (m.at("status") != "registered") continue;
      ++registered;
      EXPECT_EQ(m.at("frame"), "world");
      const Rigid3d pose = PoseFromJson(m.at("query").at("cam_from_frame"));
      EXPECT_LT(PositionError(truth.at(m.at("name")), pose), 5.0) << m.dump();
      EXPECT_LT(RotationErrorDeg(truth.at(m.at("name")), pose), 10.0) << m.dump();
    }
    EXPECT_GE(registered, 1) << preset;
    ASSERT_EQ(RunWith(AddGeoRegisterOptions, RunGeoRegister,
                      {"--config", Preset("geo-register", "5dof"), "--models",
                       c.out("lr-" + preset + ".jsonl"), "--dataset", c.dataset, "--fallback-poses",
                       c.out("rerank.sr.txt"), "-o", c.out(preset + ".txt")}),
              0);
    EXPECT_EQ(Names(ReadPoses(c.out(preset + ".txt"))), c.queries);
  }

  // The report's stage table: the model's build with its size, beside the per-query stages.
  ASSERT_EQ(RunWith(AddEvaluateOptions, RunEvaluate,
                    {"--config", Preset("evaluate", "tiny"), "--dataset", c.dataset, "--method",
                     "3D-direct=" + c.out("3d-direct.txt"), "--run-dir", c.dir.path().string(),
                     "-o", c.out("report-3d")}),
            0);
  bool model_row = false;
  const nlohmann::json report =
      ReadJsonArtifact(c.out("report-3d/evaluation.json"), kEvaluationFormat);
  for (const nlohmann::json& stage : report.at("stages")) {
    if (stage.at("tool") != "vloc-triangulate") continue;
    model_row = true;
    EXPECT_EQ(stage.at("phases_per_query")
                  .get<std::string>()
                  .rfind("model: " + std::to_string(model.size()) + " points", 0),
              0u)
        << stage.dump();
  }
  EXPECT_TRUE(model_row) << "no vloc-triangulate row in the stage table";

  // Bad input.
  EXPECT_THROW(localize("sfm-init", {"--model", c.out("global-model.h5")}), UsageError);
  EXPECT_THROW(localize("3d-direct",
                        {"--model", c.out("global-model.h5"), "--model-matching", "image-matches"}),
               UsageError)
      << "image-matches needs --model-top-k";
  // A model whose sidecar says it was built from other features (image-matches lifts keypoint
  // indices), and a model of another dataset's images.
  fs::copy_file(c.out("global-model.h5"), c.out("other-features.h5"));
  {
    nlohmann::json sidecar = ReadProvenance(ProvenancePath(c.out("global-model.h5")));
    sidecar["inputs"][0]["checksum"] = "xxh3-128:0";
    std::ofstream(ProvenancePath(c.out("other-features.h5"))) << sidecar.dump();
  }
  try {
    localize("3d-retrieval", {"--model", c.out("other-features.h5")});
    ADD_FAILURE() << "a model of other features was used";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("other local features"), std::string::npos) << e.what();
  }
  EXPECT_EQ(localize("3d-direct", {"--model", c.out("other-features.h5")}), 0)
      << "descriptor matching does not use the database keypoints";
  {
    ModelTileResult foreign;
    foreign.points.images = {"mapping/elsewhere.jpg"};
    foreign.points.xyz = {Eigen::Vector3d(1, 2, 3), Eigen::Vector3d(2, 3, 4)};
    foreign.points.error = {0.5f, 0.5f};
    foreign.points.descriptors = DescriptorMatrix::Ones(128, 2);
    foreign.points.track_offsets = {0, 1, 2};
    foreign.points.track_images = {0, 0};
    foreign.points.track_keypoints = {3, 4};
    H5File file = OpenFeatureFile(c.out("foreign.h5"), kGlobalModelFormat, H5File::Mode::kCreate);
    WriteModelTile(file, "all", foreign);
  }
  try {
    localize("3d-direct", {"--model", c.out("foreign.h5")});
    ADD_FAILURE() << "a model of another dataset was used";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("another dataset"), std::string::npos) << e.what();
  }
  std::ofstream(c.out("corrupt-model.h5")) << "not hdf5";
  EXPECT_THROW(localize("3d-direct", {"--model", c.out("corrupt-model.h5")}), FormatError);
  const fs::path no_poses = c.dir.path() / "no-poses";
  fs::copy(c.data, no_poses, fs::copy_options::recursive);
  fs::remove(no_poses / "mapping/sensors/trajectories.txt");
  try {
    RunWith(AddTriangulateOptions, RunTriangulate,
            {"--dataset", no_poses.string(), "--features", c.out("sift-mapping.h5"), "-o",
             c.out("no-poses.h5")});
    ADD_FAILURE() << "a database without poses was triangulated";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("needs the database poses"), std::string::npos)
        << e.what();
  }
  EXPECT_FALSE(fs::exists(c.out("no-poses.h5")));
}

// After CheckGlobalModel: 3D-direct saved its index beside the model; a second run loads it
// and localizes alike.
void CheckSavedModelIndex(const Chain& c) {
  auto index_note = [&](const std::string& output) {
    return ReadProvenance(ProvenancePath(c.out(output))).at("notes").at("model_index");
  };
  EXPECT_EQ(index_note("lr-3d-direct.jsonl"), "built, saved");
  EXPECT_TRUE(fs::exists(c.out("global-model.h5.flann")));
  ASSERT_EQ(LocalReconstruct(c, "3d-direct", "lr-3d-direct-again.jsonl",
                             {"--model", c.out("global-model.h5")}),
            0);
  EXPECT_EQ(index_note("lr-3d-direct-again.jsonl"), "loaded");
  auto without_timings = [&](const std::string& output) {
    std::vector<nlohmann::json> records = ReadJsonLines(c.out(output), kLocalModelsFormat);
    for (nlohmann::json& r : records) r.erase("seconds");
    return records;
  };
  EXPECT_EQ(without_timings("lr-3d-direct.jsonl"), without_timings("lr-3d-direct-again.jsonl"));
}

}  // namespace vloc::stage_tests
