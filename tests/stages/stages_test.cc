// In-process tests of every Run<Stage> (the functions the thin main.cc files call), chained as
// the pipelines chain them, on micro datasets (tests/support/micro_dataset.h): the options are
// parsed from the same presets the pipelines use, each stage's outputs are read back and
// checked, and each stage meets one bad input. The shell tests in tests/cli run the binaries.
#include <fstream>

#include <gtest/gtest.h>

#include "common/eval/pose_eval.h"
#include "common/io/features_h5.h"
#include "common/matching/mahalanobis.h"
#include "common/io/format.h"
#include "common/image/image_io.h"
#include "common/io/kapture.h"
#include "common/io/provenance.h"
#include "common/localize/global_model.h"
#include "common/io/text_artifacts.h"
#include "common/util/cli.h"
#include "common/util/error.h"
#include "common/util/random.h"
#include "stages/convert/convert.h"
#include "stages/evaluate/evaluate.h"
#include "stages/export/export.h"
#include "stages/extract/extract.h"
#include "stages/geo_register/geo_register.h"
#include "stages/local_reconstruct/local_reconstruct.h"
#include "stages/merge/merge.h"
#include "stages/rerank/rerank.h"
#include "stages/retrieve/retrieve.h"
#include "stages/train/train.h"
#include "stages/triangulate/triangulate.h"
#include "stages/verify/verify.h"
#include "tests/support/micro_dataset.h"
#include "tests/support/temp_dir.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;
using testing::MicroDataset;
using testing::TempDir;

std::string Preset(const std::string& stage, const std::string& name) {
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

int Extract(const std::vector<std::string>& args) {
  return RunWith(AddExtractOptions, RunExtract, args);
}

// A poses file as a map from image name to cam_from_world.
std::map<std::string, Rigid3d> PosesByName(const fs::path& path) {
  std::map<std::string, Rigid3d> poses;
  for (const NamedPose& p : ReadPoses(path)) poses[p.name] = p.cam_from_world;
  return poses;
}

std::set<std::string> Names(const std::vector<NamedPose>& poses) {
  std::set<std::string> out;
  for (const NamedPose& p : poses) out.insert(p.name);
  return out;
}

std::set<std::string> QueryNames(const fs::path& dataset) {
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

// The front both chains share: SIFT features of both parts (`sift_preset`), a small DenseVLAD
// model, its descriptors of both parts and the top-200 shortlist.
void ExtractTrainRetrieve(const Chain& c, const std::string& sift_preset) {
  for (const std::string part : {"mapping", "query"}) {
    ASSERT_EQ(Extract({"--config", Preset("extract-sift", sift_preset), "--dataset", c.dataset,
                       "--part", part, "--threads", "2", "-o", c.out("sift-" + part + ".h5")}),
              0);
  }
  ASSERT_EQ(RunWith(AddTrainOptions, RunTrain,
                    {"--config", Preset("train", "tiny"), "--dataset", c.dataset, "--pca-dims",
                     "16", "--clusters", "8", "-o", c.out("densevlad-model.h5")}),
            0);
  for (const std::string part : {"mapping", "query"}) {
    ASSERT_EQ(Extract({"--dataset", c.dataset, "--part", part, "--feature", "densevlad", "--model",
                       c.out("densevlad-model.h5"), "-o", c.out("global-" + part + ".h5")}),
              0);
  }
  ASSERT_EQ(RunWith(AddRetrieveOptions, RunRetrieve,
                    {"--config", Preset("retrieve", "densevlad"), "--database",
                     c.out("global-mapping.h5"), "--queries", c.out("global-query.h5"), "-o",
                     c.out("shortlist.txt")}),
            0);
}

// extract: every query has features; a resumed run computes nothing and keeps the file; a
// missing model is an error.
void CheckExtract(const Chain& c) {
  {
    const H5File f = OpenFeatureFile(c.out("sift-query.h5"), kLocalFeaturesFormat);
    const std::vector<std::string> names = ListLocalFeatureImages(f);
    EXPECT_EQ(std::set<std::string>(names.begin(), names.end()), c.queries);
    for (const std::string& n : names) EXPECT_GT(ReadLocalFeatures(f, n).size(), 100) << n;
  }
  const auto size_before = fs::file_size(c.out("sift-query.h5"));
  ASSERT_EQ(Extract({"--config", Preset("extract-sift", "tiny"), "--dataset", c.dataset, "--part",
                     "query", "-o", c.out("sift-query.h5")}),
            0);
  EXPECT_EQ(fs::file_size(c.out("sift-query.h5")), size_before);
  EXPECT_THROW(Extract({"--dataset", c.dataset, "--feature", "densevlad", "--model",
                        c.out("no-model.h5"), "-o", c.out("x.h5")}),
               Error);
}

void CheckMerge(const Chain& c) {
  // merge: two shards of the query features give the unsharded items.
  for (const std::string shard : {"0/2", "1/2"})
    ASSERT_EQ(Extract({"--config", Preset("extract-sift", "tiny"), "--dataset", c.dataset, "--part",
                       "query", "--shard", shard, "-o", c.out("sharded.h5")}),
              0);
  ASSERT_EQ(RunWith(AddMergeOptions, RunMerge, {"-o", c.out("sharded.h5"), "--shards", "2"}), 0);
  {
    const H5File merged = OpenFeatureFile(c.out("sharded.h5"), kLocalFeaturesFormat);
    const H5File whole = OpenFeatureFile(c.out("sift-query.h5"), kLocalFeaturesFormat);
    ASSERT_EQ(ListLocalFeatureImages(merged), ListLocalFeatureImages(whole));
    for (const std::string& n : ListLocalFeatureImages(whole))
      EXPECT_EQ(ReadLocalFeatures(merged, n).keypoints, ReadLocalFeatures(whole, n).keypoints);
  }
  EXPECT_THROW(RunWith(AddMergeOptions, RunMerge, {"-o", c.out("absent.h5"), "--shards", "2"}),
               Error);
}

// retrieve: a shortlist of every database image per query; descriptors of another kind are
// refused.
void CheckShortlist(const Chain& c) {
  const std::vector<RetrievalPair> shortlist = ReadPairs(c.out("shortlist.txt"));
  const size_t database_size = ReadKaptureDataset(c.data).mapping.records_camera.size();
  EXPECT_EQ(shortlist.size(), 3 * std::min<size_t>(200, database_size));  // the preset: top-200
  EXPECT_THROW(RunWith(AddRetrieveOptions, RunRetrieve,
                       {"--database", c.out("global-mapping.h5"), "--queries",
                        c.out("sift-query.h5"), "-o", c.out("bad.txt")}),
               Error);
}

void CheckRerank(const Chain& c) {
  // rerank: details per query, NN and SR poses, verified matches.
  ASSERT_EQ(RunWith(AddRerankOptions, RunRerank,
                    {"--config", Preset("rerank", "tiny"), "--dataset", c.dataset, "--pairs",
                     c.out("shortlist.txt"), "--query-features", c.out("sift-query.h5"),
                     "--database-features", c.out("sift-mapping.h5"), "-o", c.out("rerank.txt")}),
            0);
  EXPECT_EQ(ReadJsonLines(c.out("rerank.details.jsonl"), kQueryDetailsFormat).size(), 3u);
  EXPECT_EQ(Names(ReadPoses(c.out("rerank.sr.txt"))), c.queries);
  EXPECT_EQ(Names(ReadPoses(c.out("rerank.nn.txt"))), c.queries);
  {
    std::ofstream(c.out("stranger.txt")) << "query/nobody.jpg db/x.jpg\n";
    EXPECT_THROW(RunWith(AddRerankOptions, RunRerank,
                         {"--dataset", c.dataset, "--pairs", c.out("stranger.txt"),
                          "--query-features", c.out("sift-query.h5"), "--database-features",
                          c.out("sift-mapping.h5"), "-o", c.out("stranger-rerank.txt")}),
                 Error);
  }
}

// Chapter 2 in the stages: pr-sift refuses perspective images; chunklet-sift database
// features, an RCA model (vloc-train --type rca) and Mahalanobis re-ranking; per-feature needs
// chunklet-sift features.
void CheckMahalanobisRerank(const Chain& c) {
  EXPECT_THROW(Extract({"--dataset", c.dataset, "--feature", "pr-sift", "-o", c.out("pr.h5")}),
               UsageError);
  const std::vector<std::string> small = {"--max-image-side", "240", "--max-keypoints", "300",
                                          "--threads",        "2"};
  auto with = [&](std::vector<std::string> a) {
    a.insert(a.end(), small.begin(), small.end());
    return a;
  };
  ASSERT_EQ(Extract(with({"--dataset", c.dataset, "--feature", "chunklet-sift", "--max-chunklets",
                          "300", "-o", c.out("chunklet-mapping.h5")})),
            0);
  ASSERT_EQ(Extract(with({"--dataset", c.dataset, "--part", "query", "-o", c.out("sift-q240.h5")})),
            0);
  {
    const H5File f = OpenFeatureFile(c.out("chunklet-mapping.h5"), kLocalFeaturesFormat);
    for (const std::string& n : ListLocalFeatureImages(f)) {
      const LocalFeatures features = ReadLocalFeatures(f, n);
      EXPECT_LE(features.size(), 300);
      EXPECT_EQ(ReadDescriptorVariation(f, n).size(), features.size());
    }
  }
  // Without the variation (the street pipeline's chunklets, Euclidean matching): ordinary
  // local features, refused by the Mahalanobis reader. A few images, the tiny preset.
  ASSERT_EQ(Extract(with({"--config", Preset("extract-chunklet-sift", "tiny"), "--dataset",
                          c.dataset, "--no-chunklet-variation", "--shard", "0/60", "-o",
                          c.out("chunklets-plain.h5")})),
            0);
  {
    const H5File f =
        OpenFeatureFile(c.out("chunklets-plain.shard-0-of-60.h5"), kLocalFeaturesFormat);
    const std::vector<std::string> names = ListLocalFeatureImages(f);
    ASSERT_GE(names.size(), 1u);
    for (const std::string& n : names) {
      EXPECT_GT(ReadLocalFeatures(f, n).size(), 0) << n;
      EXPECT_FALSE(HasDescriptorVariation(f, n)) << n;
      EXPECT_THROW(ReadDescriptorVariation(f, n), FormatError) << n;
    }
  }
  ASSERT_EQ(RunWith(AddTrainOptions, RunTrain,
                    {"--dataset", c.dataset, "--type", "rca", "--features",
                     c.out("chunklet-mapping.h5"), "-o", c.out("rca.h5")}),
            0);
  EXPECT_EQ(ReadRcaModel(c.out("rca.h5")).covariance.rows(), 128);
  // The tentative matches of every candidate, summed (the details' "matches").
  auto tentative = [&](const std::string& run) {
    int total = 0;
    for (const nlohmann::json& q :
         ReadJsonLines(c.out(run + ".details.jsonl"), kQueryDetailsFormat))
      for (const nlohmann::json& cand : q.at("candidates")) total += cand.at("matches").get<int>();
    return total;
  };
  // vloc-rerank of the tiny shortlist into `database`, then the run's own flags.
  auto rerank = [&](const std::string& database, std::vector<std::string> flags) {
    std::vector<std::string> args = {"--config",
                                     Preset("rerank", "tiny"),
                                     "--dataset",
                                     c.dataset,
                                     "--pairs",
                                     c.out("shortlist.txt"),
                                     "--query-features",
                                     c.out("sift-q240.h5"),
                                     "--database-features",
                                     c.out(database)};
    args.insert(args.end(), flags.begin(), flags.end());
    return RunWith(AddRerankOptions, RunRerank, args);
  };
  for (const std::string metric : {"per-feature", "common", "per-feature-mutual"}) {
    const bool mutual = metric == "per-feature-mutual";
    std::vector<std::string> flags = {"--descriptor-metric",
                                      mutual ? "per-feature" : metric,
                                      "--rca",
                                      c.out("rca.h5"),
                                      "-o",
                                      c.out("rerank-" + metric + ".txt")};
    if (mutual) flags.push_back("--mutual");
    ASSERT_EQ(rerank("chunklet-mapping.h5", flags), 0);
    int verified = 0;
    const auto details =
        ReadJsonLines(c.out("rerank-" + metric + ".details.jsonl"), kQueryDetailsFormat);
    for (const nlohmann::json& q : details) verified += q.value("verified", 0);
    EXPECT_EQ(details.size(), 3u);
    EXPECT_GT(verified, 0) << metric;
  }
  // --mutual reaches the Mahalanobis matcher: it only removes tentative matches.
  EXPECT_LT(tentative("rerank-per-feature-mutual"), tentative("rerank-per-feature"));
  EXPECT_GT(tentative("rerank-per-feature-mutual"), 0);
  EXPECT_THROW(rerank("sift-mapping.h5",
                      {"--descriptor-metric", "per-feature", "-o", c.out("rerank-plain.txt")}),
               Error);
  EXPECT_THROW(rerank("chunklet-mapping.h5", {"--descriptor-metric", "common", "--max-distance",
                                              "0.5", "-o", c.out("rerank-capped.txt")}),
               UsageError);
}

void CheckConvert(const Chain& c) {
  // convert: the query features into kapture's reconstruction/ folder (byte layout as the
  // spec says) and back, unchanged. A copy of the c.dataset's text files is enough.
  {
    const fs::path copy = c.dir.path() / "kapture-copy";
    for (const std::string part : {"mapping", "query"}) {
      fs::create_directories(copy / part / "sensors");
      for (const auto& entry : fs::directory_iterator(c.data / part / "sensors"))
        if (entry.is_regular_file()) fs::copy(entry.path(), copy / part / "sensors");
    }
    ASSERT_EQ(RunWith(AddConvertOptions, RunConvert,
                      {"--to", "kapture", "--dataset", copy.string(), "--part", "query",
                       "--local-features", c.out("sift-query.h5")}),
              0);
    const H5File vloc_file = OpenFeatureFile(c.out("sift-query.h5"), kLocalFeaturesFormat);
    const LocalFeatures first = ReadLocalFeatures(vloc_file, "query/q0003.jpg");
    const fs::path kpt = copy / "query/reconstruction/keypoints/vloc_sift/query/q0003.jpg.kpt";
    ASSERT_TRUE(fs::exists(kpt));
    EXPECT_EQ(fs::file_size(kpt), static_cast<uintmax_t>(first.size()) * 4 * sizeof(float));
    {
      std::ifstream in(kpt, std::ios::binary);
      float xy[2];
      in.read(reinterpret_cast<char*>(xy), sizeof(xy));
      EXPECT_EQ(xy[0], first.keypoints(0, 0));
      EXPECT_EQ(xy[1], first.keypoints(0, 1));
      std::ifstream type(copy / "query/reconstruction/descriptors/vloc_rootsift/descriptors.txt");
      std::string text((std::istreambuf_iterator<char>(type)), std::istreambuf_iterator<char>());
      EXPECT_NE(text.find("vloc_rootsift, float32, 128, vloc_sift, L2"), std::string::npos) << text;
    }
    ASSERT_EQ(RunWith(AddConvertOptions, RunConvert,
                      {"--to", "vloc", "--dataset", copy.string(), "--part", "query",
                       "--local-features", c.out("from-kapture.h5")}),
              0);
    const H5File back = OpenFeatureFile(c.out("from-kapture.h5"), kLocalFeaturesFormat);
    for (const std::string& name : ListLocalFeatureImages(vloc_file)) {
      const LocalFeatures a = ReadLocalFeatures(vloc_file, name), b = ReadLocalFeatures(back, name);
      EXPECT_EQ(a.keypoints, b.keypoints) << name;
      EXPECT_EQ(a.descriptors, b.descriptors) << name;
      EXPECT_EQ(a.scales, b.scales) << name;
    }
    // Matches of the re-ranked pairs: vloc -> kapture -> vloc, the same verified matches.
    ASSERT_EQ(RunWith(AddConvertOptions, RunConvert,
                      {"--to", "kapture", "--dataset", copy.string(), "--part", "query",
                       "--matches", c.out("rerank.matches.h5"), "--pairs", c.out("rerank.txt")}),
              0);
    ASSERT_EQ(RunWith(AddConvertOptions, RunConvert,
                      {"--to", "vloc", "--dataset", copy.string(), "--part", "query", "--matches",
                       c.out("matches-back.h5"), "--pairs", c.out("rerank.txt")}),
              0);
    const H5File matches = OpenFeatureFile(c.out("rerank.matches.h5"), kMatchesFormat);
    const H5File matches_back = OpenFeatureFile(c.out("matches-back.h5"), kMatchesFormat);
    int pairs_with_matches = 0;
    for (const RetrievalPair& p : ReadPairs(c.out("rerank.txt"))) {
      ASSERT_EQ(HasMatches(matches, p.query, p.database),
                HasMatches(matches_back, p.query, p.database));
      if (!HasMatches(matches, p.query, p.database)) continue;
      ++pairs_with_matches;
      EXPECT_EQ(ReadMatches(matches, p.query, p.database).matches0,
                ReadMatches(matches_back, p.query, p.database).matches0);
    }
    EXPECT_GT(pairs_with_matches, 0);
    fs::resize_file(kpt, fs::file_size(kpt) - 3);  // a torn file is named
    EXPECT_THROW(RunWith(AddConvertOptions, RunConvert,
                         {"--to", "vloc", "--dataset", copy.string(), "--part", "query",
                          "--local-features", c.out("torn.h5")}),
                 FormatError);
  }
}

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

// vloc-local-reconstruct with a preset on the chain's re-ranked shortlist and matches.
int LocalReconstruct(const Chain& c, const std::string& preset, const std::string& output,
                     const std::vector<std::string>& extra, const std::string& dataset = "") {
  std::vector<std::string> args = {"--config",
                                   Preset("local-reconstruct", preset),
                                   "--dataset",
                                   dataset.empty() ? c.dataset : dataset,
                                   "--pairs",
                                   c.out("rerank.txt"),
                                   "--query-features",
                                   c.out("sift-query.h5"),
                                   "--database-features",
                                   c.out("sift-mapping.h5"),
                                   "--matches",
                                   c.out("rerank.matches.h5"),
                                   "--anchor-poses",
                                   c.out("rerank.sr.txt"),
                                   "--workspace-root",
                                   c.dir.path().string(),
                                   "-o",
                                   c.out(output)};
  args.insert(args.end(), extra.begin(), extra.end());
  return RunWith(AddLocalReconstructOptions, RunLocalReconstruct, args);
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
  std::vector<std::string> args = {"--config",
                                   Preset("local-reconstruct", "sfm-init-gps-vs"),
                                   "--dataset",
                                   c.dataset,
                                   "--pairs",
                                   c.out("rerank.txt"),
                                   "--query-features",
                                   c.out("sift-query.h5"),
                                   "--database-features",
                                   c.out("starved-mapping.h5"),
                                   "--anchor-poses",
                                   c.out("rerank.sr.txt"),
                                   "--workspace-root",
                                   c.dir.path().string(),
                                   "-o",
                                   c.out("lr-starved.jsonl")};
  ASSERT_EQ(RunWith(AddLocalReconstructOptions, RunLocalReconstruct, args), 0);
  for (const nlohmann::json& m : ReadJsonLines(c.out("lr-starved.jsonl"), kLocalModelsFormat))
    EXPECT_NE(m.at("status"), "registered") << m.dump();
  args.back() = c.out("lr-retried.jsonl");  // -o comes last; options go in front of it
  args.insert(args.begin(), {"--view-synthesis-features", c.out("sift-mapping.h5")});
  ASSERT_EQ(RunWith(AddLocalReconstructOptions, RunLocalReconstruct, args), 0);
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
  args.back() = c.out("lr-mismatched.jsonl");
  args.insert(args.begin(), {"--matches", c.out("rerank.matches.h5")});
  EXPECT_THROW(RunWith(AddLocalReconstructOptions, RunLocalReconstruct, args), FormatError);
  args.insert(args.begin(), {"--variant", "rgbd"});
  EXPECT_THROW(RunWith(AddLocalReconstructOptions, RunLocalReconstruct, args), UsageError);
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

void CheckExportAndEvaluate(const Chain& c) {
  // export: the LTVL submission, bare file names and no header line; names that collide
  // once shortened are refused.
  ASSERT_EQ(RunWith(AddExportOptions, RunExport,
                    {"--poses", c.out("poses.txt"), "--format", "ltvl", "-o", c.out("ltvl.txt")}),
            0);
  {
    std::ifstream in(c.out("ltvl.txt"));
    std::string first;
    std::getline(in, first);
    EXPECT_EQ(first.rfind("q0003.jpg ", 0), 0u) << first;
    std::ofstream(c.out("clash.txt")) << "a/x.jpg 1 0 0 0 0 0 0\nb/x.jpg 1 0 0 0 0 0 0\n";
    EXPECT_THROW(RunWith(AddExportOptions, RunExport,
                         {"--poses", c.out("clash.txt"), "-o", c.out("clash-ltvl.txt")}),
                 Error);
  }

  // evaluate: the table's numbers are the errors' recall; the LTVL file's bare names are
  // matched to their c.queries, so it scores as the poses it came from.
  ASSERT_EQ(RunWith(AddEvaluateOptions, RunEvaluate,
                    {"--config", Preset("evaluate", "tiny"), "--dataset", c.dataset, "--method",
                     "SR=" + c.out("rerank.sr.txt"), "--method",
                     "SR-SfM-init=" + c.out("poses.txt"), "--method", "LTVL=" + c.out("ltvl.txt"),
                     "--method", "SR-SfM-init=" + c.out("poses.txt"), "-o", c.out("report")}),
            0);
  const nlohmann::json evaluation =
      ReadJsonArtifact(c.out("report/evaluation.json"), kEvaluationFormat);
  ASSERT_EQ(evaluation.at("methods").size(), 3u);
  EXPECT_EQ(evaluation.at("methods")[2].at("recall"), evaluation.at("methods")[1].at("recall"));
  EXPECT_EQ(evaluation.at("methods")[2].at("names_matched_by_file_name"), 3);
  const std::vector<QueryError> errors = ComputeErrors(
      ReadPoses(c.data / "ground_truth" / "query_poses.txt"), ReadPoses(c.out("poses.txt")), false);
  const nlohmann::json& first = evaluation.at("methods")[1].at("recall")[0];
  EXPECT_DOUBLE_EQ(
      first.at("recall").get<double>(),
      Recall(errors, {first.at("meters").get<double>(), first.at("degrees").get<double>()}));
  for (const std::string f : {"report.html", "report.md", "cdf_position.png", "table.txt"})
    EXPECT_TRUE(fs::exists(c.dir.path() / "report" / f)) << f;
  EXPECT_THROW(RunWith(AddEvaluateOptions, RunEvaluate,
                       {"--dataset", c.dataset, "--method", "X=" + c.out("absent.txt"), "-o",
                        c.out("report2")}),
               Error);
  EXPECT_THROW(RunWith(AddEvaluateOptions, RunEvaluate,
                       {"--dataset", c.dataset, "--method", "SR=" + c.out("rerank.sr.txt"),
                        "--method", "SR=" + c.out("poses.txt"), "-o", c.out("report3")}),
               UsageError);
}

// rerank (homography), local-reconstruct --variant rgbd (SparsePE) and verify (DensePV).
void CheckRgbdAndVerify(const Chain& c) {
  ASSERT_EQ(RunWith(AddRerankOptions, RunRerank,
                    {"--config", Preset("rerank", "indoor-sparse"), "--dataset", c.dataset,
                     "--pairs", c.out("shortlist.txt"), "--query-features", c.out("sift-query.h5"),
                     "--database-features", c.out("sift-mapping.h5"), "-o", c.out("rerank.txt")}),
            0);
  ASSERT_EQ(RunWith(AddLocalReconstructOptions, RunLocalReconstruct,
                    {"--config", Preset("local-reconstruct", "rgbd-sparse"), "--dataset", c.dataset,
                     "--pairs", c.out("rerank.txt"), "--query-features", c.out("sift-query.h5"),
                     "--database-features", c.out("sift-mapping.h5"), "--anchor-poses",
                     c.out("rerank.sr.txt"), "-o", c.out("lr-rgbd.jsonl")}),
            0);
  const std::vector<nlohmann::json> candidates =
      ReadJsonLines(c.out("lr-rgbd.jsonl"), kPoseCandidatesFormat);
  ASSERT_EQ(candidates.size(), c.queries.size());
  EXPECT_EQ(Names(ReadPoses(c.out("lr-rgbd.poses.txt"))), c.queries);
  ASSERT_EQ(RunWith(AddVerifyOptions, RunVerify,
                    {"--config", Preset("verify", "densepv"), "--dataset", c.dataset,
                     "--candidates", c.out("lr-rgbd.jsonl"), "-o", c.out("verified.txt")}),
            0);
  EXPECT_EQ(Names(ReadPoses(c.out("verified.txt"))), c.queries);
  EXPECT_EQ(ReadJsonLines(c.out("verified.details.jsonl"), kVerificationFormat).size(),
            c.queries.size());
  // The SparsePE pose is the usable candidate with the most inliers (else the SR pose); the
  // verified pose is one of the candidates' (else that pose). Accuracy on a real building is
  // the benchmark's business (bench/localize), on an easy case cli.indoor's.
  std::map<std::string, Rigid3d> best, verified, sr;
  for (const NamedPose& p : ReadPoses(c.out("lr-rgbd.poses.txt"))) best[p.name] = p.cam_from_world;
  for (const NamedPose& p : ReadPoses(c.out("verified.txt"))) verified[p.name] = p.cam_from_world;
  for (const NamedPose& p : ReadPoses(c.out("rerank.sr.txt"))) sr[p.name] = p.cam_from_world;
  for (const nlohmann::json& record : candidates) {
    const std::string name = record.at("name");
    int most = -1, chosen = -1;
    std::vector<Rigid3d> poses;
    for (size_t i = 0; i < record.at("candidates").size(); ++i) {
      const nlohmann::json& c = record.at("candidates")[i];
      if (c.contains("cam_from_world")) poses.push_back(PoseFromJson(c.at("cam_from_world")));
      if (c.at("status") == "ok" && c.at("inliers").get<int>() > most)
        most = c.at("inliers").get<int>(), chosen = static_cast<int>(i);
    }
    const Rigid3d expected =
        chosen >= 0 ? PoseFromJson(record.at("candidates")[chosen].at("cam_from_world"))
                    : sr.at(name);
    EXPECT_LT(PositionError(best.at(name), expected), 1e-9) << name;
    poses.push_back(sr.at(name));
    double nearest = INFINITY;
    for (const Rigid3d& p : poses) nearest = std::min(nearest, PositionError(verified.at(name), p));
    EXPECT_LT(nearest, 1e-9) << name;
  }
  // A candidates file of another kind is refused.
  EXPECT_THROW(RunWith(AddVerifyOptions, RunVerify,
                       {"--dataset", c.dataset, "--candidates", c.out("rerank.details.jsonl"), "-o",
                        c.out("bad.txt")}),
               Error);
}

void CheckKaptureDepth(const Chain& c) {
  // kapture's raw float32 depth (vloc-synth --depth-format kapture) reads as the PNG's
  // millimetres do, to their quantization.
  {
    const fs::path raw =
        MicroDataset("building", {"query/q0000.jpg"}, 2, synth::DepthFormat::kKapture);
    const KaptureDataset png_dataset = ReadKaptureDataset(c.data),
                         raw_dataset = ReadKaptureDataset(raw);
    ASSERT_FALSE(raw_dataset.mapping.records_depth.empty());
    const KaptureRecord& record = raw_dataset.mapping.records_depth[0];
    EXPECT_EQ(fs::path(record.path).extension(), ".depth");
    const Camera& camera = raw_dataset.mapping.CameraOf(record.device_id);
    const cv::Mat metres = ReadDepthMap(RecordsDataDir(raw_dataset.MappingRoot()) / record.path,
                                        camera.width, camera.height);
    EXPECT_EQ(fs::file_size(RecordsDataDir(raw_dataset.MappingRoot()) / record.path),
              static_cast<uintmax_t>(camera.width) * camera.height * 4);
    std::string png_path = record.path + ".png";
    const cv::Mat millimetres = ReadDepthMap(RecordsDataDir(png_dataset.MappingRoot()) / png_path);
    double worst = 0;
    for (int y = 0; y < metres.rows; ++y)
      for (int x = 0; x < metres.cols; ++x)
        if (millimetres.at<float>(y, x) > 0)
          worst = std::max(worst, std::abs(static_cast<double>(metres.at<float>(y, x)) -
                                           millimetres.at<float>(y, x)));
    EXPECT_LE(worst, 0.0005 + 1e-6);
  }
}

// extract (sift, densevlad), train, retrieve, rerank, convert, local-reconstruct (sfm-init),
// geo-register, export, evaluate and merge on a micro city: 3 queries (ones that the tiny
// city's SR-SfM init. registers) and the database views within 20 m of them.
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

TEST(Stages, OutdoorChain) {
  const Chain c(
      MicroDataset("city", {"query/q0003.jpg", "query/q0011.jpg", "query/q0014.jpg"}, 20));
  ASSERT_EQ(c.queries.size(), 3u);
  ASSERT_NO_FATAL_FAILURE(ExtractTrainRetrieve(c, "tiny"));
  ASSERT_NO_FATAL_FAILURE(CheckExtract(c));
  ASSERT_NO_FATAL_FAILURE(CheckMerge(c));
  ASSERT_NO_FATAL_FAILURE(CheckShortlist(c));
  ASSERT_NO_FATAL_FAILURE(CheckRerank(c));
  ASSERT_NO_FATAL_FAILURE(CheckMahalanobisRerank(c));
  ASSERT_NO_FATAL_FAILURE(CheckConvert(c));
  ASSERT_NO_FATAL_FAILURE(CheckLocalReconstructAndGeoRegister(c));
  ASSERT_NO_FATAL_FAILURE(CheckP3pRegistrarAndGeoRegistration(c));
  ASSERT_NO_FATAL_FAILURE(CheckViewSynthesisRetry(c));
  ASSERT_NO_FATAL_FAILURE(CheckNoisyDatabasePoses(c));
  ASSERT_NO_FATAL_FAILURE(CheckAccelerometerGravity(c));
  ASSERT_NO_FATAL_FAILURE(CheckGlobalModel(c));
  ASSERT_NO_FATAL_FAILURE(CheckSavedModelIndex(c));
  ASSERT_NO_FATAL_FAILURE(CheckExportAndEvaluate(c));
}

// extract (sift, densevlad), train, retrieve, rerank (homography), local-reconstruct --variant
// rgbd (SparsePE) and verify (DensePV) on a micro building: 2 queries and the RGB-D views
// within 6 m of them; kapture's raw depth format.
TEST(Stages, IndoorChain) {
  const Chain c(MicroDataset("building", {"query/q0000.jpg", "query/q0001.jpg"}, 6));
  ASSERT_NO_FATAL_FAILURE(ExtractTrainRetrieve(c, "default"));
  ASSERT_NO_FATAL_FAILURE(CheckRgbdAndVerify(c));
  ASSERT_NO_FATAL_FAILURE(CheckKaptureDepth(c));
}

}  // namespace
}  // namespace vloc
