// In-process tests of every Run<Stage> (the functions the thin main.cc files call), chained as
// the pipelines chain them, on micro datasets (tests/support/micro_dataset.h): the options are
// parsed from the same presets the pipelines use, each stage's outputs are read back and
// checked, and each stage meets one bad input. The shell tests in tests/cli run the binaries.
#include <fstream>

#include <gtest/gtest.h>

#include "common/eval/pose_eval.h"
#include "common/io/features_h5.h"
#include "common/io/format.h"
#include "common/image/image_io.h"
#include "common/io/kapture.h"
#include "common/io/text_artifacts.h"
#include "common/util/cli.h"
#include "common/util/error.h"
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

// extract (sift, densevlad), train, retrieve, rerank, local-reconstruct (sfm-init),
// geo-register, evaluate and merge on a micro city: 3 queries (ones that the tiny city's
// SR-SfM init. registers) and the database views within 20 m of them.
TEST(Stages, OutdoorChain) {
  const fs::path data =
      MicroDataset("city", {"query/q0003.jpg", "query/q0011.jpg", "query/q0014.jpg"}, 20);
  const std::string dataset = data.string();
  const std::set<std::string> queries = QueryNames(data);
  ASSERT_EQ(queries.size(), 3u);
  TempDir dir;
  auto out = [&](const std::string& name) { return (dir.path() / name).string(); };

  // extract: local features of both parts; a resumed run computes nothing and keeps the file.
  for (const std::string part : {"mapping", "query"}) {
    ASSERT_EQ(
        Extract({"--config", Preset("extract-sift", "tiny"), "--dataset", dataset, "--part", part,
                 "--feature", "sift", "--threads", "2", "-o", out("sift-" + part + ".h5")}),
        0);
  }
  {
    const H5File f = OpenFeatureFile(out("sift-query.h5"), kLocalFeaturesFormat);
    const std::vector<std::string> names = ListLocalFeatureImages(f);
    EXPECT_EQ(std::set<std::string>(names.begin(), names.end()), queries);
    for (const std::string& n : names) EXPECT_GT(ReadLocalFeatures(f, n).size(), 100) << n;
  }
  const auto size_before = fs::file_size(out("sift-query.h5"));
  ASSERT_EQ(Extract({"--config", Preset("extract-sift", "tiny"), "--dataset", dataset, "--part",
                     "query", "-o", out("sift-query.h5")}),
            0);
  EXPECT_EQ(fs::file_size(out("sift-query.h5")), size_before);
  EXPECT_THROW(Extract({"--dataset", dataset, "--feature", "densevlad", "--model",
                        out("no-model.h5"), "-o", out("x.h5")}),
               Error);

  // merge: two shards of the query features give the unsharded items.
  for (const std::string shard : {"0/2", "1/2"})
    ASSERT_EQ(Extract({"--config", Preset("extract-sift", "tiny"), "--dataset", dataset, "--part",
                       "query", "--shard", shard, "-o", out("sharded.h5")}),
              0);
  ASSERT_EQ(RunWith(AddMergeOptions, RunMerge, {"-o", out("sharded.h5"), "--shards", "2"}), 0);
  {
    const H5File merged = OpenFeatureFile(out("sharded.h5"), kLocalFeaturesFormat);
    const H5File whole = OpenFeatureFile(out("sift-query.h5"), kLocalFeaturesFormat);
    ASSERT_EQ(ListLocalFeatureImages(merged), ListLocalFeatureImages(whole));
    for (const std::string& n : ListLocalFeatureImages(whole))
      EXPECT_EQ(ReadLocalFeatures(merged, n).keypoints, ReadLocalFeatures(whole, n).keypoints);
  }
  EXPECT_THROW(RunWith(AddMergeOptions, RunMerge, {"-o", out("absent.h5"), "--shards", "2"}),
               Error);

  // train + extract densevlad + retrieve: a shortlist of every database image per query.
  ASSERT_EQ(RunWith(AddTrainOptions, RunTrain,
                    {"--config", Preset("train", "tiny"), "--dataset", dataset, "--pca-dims", "16",
                     "--clusters", "8", "-o", out("densevlad-model.h5")}),
            0);
  for (const std::string part : {"mapping", "query"}) {
    ASSERT_EQ(Extract({"--dataset", dataset, "--part", part, "--feature", "densevlad", "--model",
                       out("densevlad-model.h5"), "-o", out("global-" + part + ".h5")}),
              0);
  }
  ASSERT_EQ(
      RunWith(AddRetrieveOptions, RunRetrieve,
              {"--config", Preset("retrieve", "densevlad"), "--database", out("global-mapping.h5"),
               "--queries", out("global-query.h5"), "-o", out("shortlist.txt")}),
      0);
  const std::vector<RetrievalPair> shortlist = ReadPairs(out("shortlist.txt"));
  const size_t database_size = ReadKaptureDataset(data).mapping.records_camera.size();
  EXPECT_EQ(shortlist.size(), 3 * std::min<size_t>(100, database_size));
  EXPECT_THROW(RunWith(AddRetrieveOptions, RunRetrieve,
                       {"--database", out("global-mapping.h5"), "--queries", out("sift-query.h5"),
                        "-o", out("bad.txt")}),
               Error);

  // rerank: details per query, NN and SR poses, verified matches.
  ASSERT_EQ(RunWith(AddRerankOptions, RunRerank,
                    {"--config", Preset("rerank", "tiny"), "--dataset", dataset, "--pairs",
                     out("shortlist.txt"), "--query-features", out("sift-query.h5"),
                     "--database-features", out("sift-mapping.h5"), "-o", out("rerank.txt")}),
            0);
  EXPECT_EQ(ReadJsonLines(out("rerank.details.jsonl"), kQueryDetailsFormat).size(), 3u);
  EXPECT_EQ(Names(ReadPoses(out("rerank.sr.txt"))), queries);
  EXPECT_EQ(Names(ReadPoses(out("rerank.nn.txt"))), queries);
  {
    std::ofstream(out("stranger.txt")) << "query/nobody.jpg db/x.jpg\n";
    EXPECT_THROW(RunWith(AddRerankOptions, RunRerank,
                         {"--dataset", dataset, "--pairs", out("stranger.txt"), "--query-features",
                          out("sift-query.h5"), "--database-features", out("sift-mapping.h5"), "-o",
                          out("stranger-rerank.txt")}),
                 Error);
  }

  // convert: the query features into kapture's reconstruction/ folder (byte layout as the
  // spec says) and back, unchanged. A copy of the dataset's text files is enough.
  {
    const fs::path copy = dir.path() / "kapture-copy";
    for (const std::string part : {"mapping", "query"}) {
      fs::create_directories(copy / part / "sensors");
      for (const auto& entry : fs::directory_iterator(data / part / "sensors"))
        if (entry.is_regular_file()) fs::copy(entry.path(), copy / part / "sensors");
    }
    ASSERT_EQ(RunWith(AddConvertOptions, RunConvert,
                      {"--to", "kapture", "--dataset", copy.string(), "--part", "query",
                       "--local-features", out("sift-query.h5")}),
              0);
    const H5File vloc_file = OpenFeatureFile(out("sift-query.h5"), kLocalFeaturesFormat);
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
                       "--local-features", out("from-kapture.h5")}),
              0);
    const H5File back = OpenFeatureFile(out("from-kapture.h5"), kLocalFeaturesFormat);
    for (const std::string& name : ListLocalFeatureImages(vloc_file)) {
      const LocalFeatures a = ReadLocalFeatures(vloc_file, name), b = ReadLocalFeatures(back, name);
      EXPECT_EQ(a.keypoints, b.keypoints) << name;
      EXPECT_EQ(a.descriptors, b.descriptors) << name;
      EXPECT_EQ(a.scales, b.scales) << name;
    }
    // Matches of the re-ranked pairs: vloc -> kapture -> vloc, the same verified matches.
    ASSERT_EQ(RunWith(AddConvertOptions, RunConvert,
                      {"--to", "kapture", "--dataset", copy.string(), "--part", "query",
                       "--matches", out("rerank.matches.h5"), "--pairs", out("rerank.txt")}),
              0);
    ASSERT_EQ(RunWith(AddConvertOptions, RunConvert,
                      {"--to", "vloc", "--dataset", copy.string(), "--part", "query", "--matches",
                       out("matches-back.h5"), "--pairs", out("rerank.txt")}),
              0);
    const H5File matches = OpenFeatureFile(out("rerank.matches.h5"), kMatchesFormat);
    const H5File matches_back = OpenFeatureFile(out("matches-back.h5"), kMatchesFormat);
    int pairs_with_matches = 0;
    for (const RetrievalPair& p : ReadPairs(out("rerank.txt"))) {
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
                          "--local-features", out("torn.h5")}),
                 FormatError);
  }

  // local-reconstruct (sfm-init) and geo-register: a record and a pose per query.
  ASSERT_EQ(RunWith(AddLocalReconstructOptions, RunLocalReconstruct,
                    {"--config", Preset("local-reconstruct", "sfm-init"), "--dataset", dataset,
                     "--pairs", out("rerank.txt"), "--query-features", out("sift-query.h5"),
                     "--database-features", out("sift-mapping.h5"), "--matches",
                     out("rerank.matches.h5"), "--anchor-poses", out("rerank.sr.txt"),
                     "--workspace-root", dir.path().string(), "-o", out("lr.jsonl")}),
            0);
  const std::vector<nlohmann::json> models = ReadJsonLines(out("lr.jsonl"), kLocalModelsFormat);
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
  ASSERT_EQ(
      RunWith(AddGeoRegisterOptions, RunGeoRegister,
              {"--config", Preset("geo-register", "5dof"), "--models", out("lr.jsonl"), "--dataset",
               dataset, "--fallback-poses", out("rerank.sr.txt"), "-o", out("poses.txt")}),
      0);
  EXPECT_EQ(Names(ReadPoses(out("poses.txt"))), queries);

  // export: the LTVL submission, bare file names and no header line; names that collide
  // once shortened are refused.
  ASSERT_EQ(RunWith(AddExportOptions, RunExport,
                    {"--poses", out("poses.txt"), "--format", "ltvl", "-o", out("ltvl.txt")}),
            0);
  {
    std::ifstream in(out("ltvl.txt"));
    std::string first;
    std::getline(in, first);
    EXPECT_EQ(first.rfind("q0003.jpg ", 0), 0u) << first;
    std::ofstream(out("clash.txt")) << "a/x.jpg 1 0 0 0 0 0 0\nb/x.jpg 1 0 0 0 0 0 0\n";
    EXPECT_THROW(RunWith(AddExportOptions, RunExport,
                         {"--poses", out("clash.txt"), "-o", out("clash-ltvl.txt")}),
                 Error);
  }

  // evaluate: the table's numbers are the errors' recall; the LTVL file's bare names are
  // matched to their queries, so it scores as the poses it came from.
  ASSERT_EQ(RunWith(AddEvaluateOptions, RunEvaluate,
                    {"--config", Preset("evaluate", "tiny"), "--dataset", dataset, "--method",
                     "SR=" + out("rerank.sr.txt"), "--method", "SR-SfM-init=" + out("poses.txt"),
                     "--method", "LTVL=" + out("ltvl.txt"), "-o", out("report")}),
            0);
  const nlohmann::json evaluation =
      ReadJsonArtifact(out("report/evaluation.json"), kEvaluationFormat);
  ASSERT_EQ(evaluation.at("methods").size(), 3u);
  EXPECT_EQ(evaluation.at("methods")[2].at("recall"), evaluation.at("methods")[1].at("recall"));
  EXPECT_EQ(evaluation.at("methods")[2].at("names_matched_by_file_name"), 3);
  const std::vector<QueryError> errors = ComputeErrors(
      ReadPoses(data / "ground_truth" / "query_poses.txt"), ReadPoses(out("poses.txt")), false);
  const nlohmann::json& first = evaluation.at("methods")[1].at("recall")[0];
  EXPECT_DOUBLE_EQ(
      first.at("recall").get<double>(),
      Recall(errors, {first.at("meters").get<double>(), first.at("degrees").get<double>()}));
  for (const std::string f : {"report.html", "report.md", "cdf_position.png", "table.txt"})
    EXPECT_TRUE(fs::exists(dir.path() / "report" / f)) << f;
  EXPECT_THROW(
      RunWith(AddEvaluateOptions, RunEvaluate,
              {"--dataset", dataset, "--method", "X=" + out("absent.txt"), "-o", out("report2")}),
      Error);
}

// extract (sift, densevlad), train, retrieve, rerank (homography), local-reconstruct --variant
// rgbd (SparsePE) and verify (DensePV) on a micro building: 2 queries and the RGB-D views
// within 6 m of them.
TEST(Stages, IndoorChain) {
  const fs::path data = MicroDataset("building", {"query/q0000.jpg", "query/q0001.jpg"}, 6);
  const std::string dataset = data.string();
  const std::set<std::string> queries = QueryNames(data);
  TempDir dir;
  auto out = [&](const std::string& name) { return (dir.path() / name).string(); };
  for (const std::string part : {"mapping", "query"}) {
    ASSERT_EQ(Extract({"--config", Preset("extract-sift", "default"), "--dataset", dataset,
                       "--part", part, "-o", out("sift-" + part + ".h5")}),
              0);
  }
  ASSERT_EQ(RunWith(AddTrainOptions, RunTrain,
                    {"--config", Preset("train", "tiny"), "--dataset", dataset, "--pca-dims", "16",
                     "--clusters", "8", "-o", out("model.h5")}),
            0);
  for (const std::string part : {"mapping", "query"}) {
    ASSERT_EQ(Extract({"--dataset", dataset, "--part", part, "--feature", "densevlad", "--model",
                       out("model.h5"), "-o", out("global-" + part + ".h5")}),
              0);
  }
  ASSERT_EQ(
      RunWith(AddRetrieveOptions, RunRetrieve,
              {"--config", Preset("retrieve", "densevlad"), "--database", out("global-mapping.h5"),
               "--queries", out("global-query.h5"), "-o", out("shortlist.txt")}),
      0);
  ASSERT_EQ(RunWith(AddRerankOptions, RunRerank,
                    {"--config", Preset("rerank", "indoor-sparse"), "--dataset", dataset, "--pairs",
                     out("shortlist.txt"), "--query-features", out("sift-query.h5"),
                     "--database-features", out("sift-mapping.h5"), "-o", out("rerank.txt")}),
            0);
  ASSERT_EQ(RunWith(AddLocalReconstructOptions, RunLocalReconstruct,
                    {"--config", Preset("local-reconstruct", "rgbd-sparse"), "--dataset", dataset,
                     "--pairs", out("rerank.txt"), "--query-features", out("sift-query.h5"),
                     "--database-features", out("sift-mapping.h5"), "--anchor-poses",
                     out("rerank.sr.txt"), "-o", out("lr-rgbd.jsonl")}),
            0);
  const std::vector<nlohmann::json> candidates =
      ReadJsonLines(out("lr-rgbd.jsonl"), kPoseCandidatesFormat);
  ASSERT_EQ(candidates.size(), queries.size());
  EXPECT_EQ(Names(ReadPoses(out("lr-rgbd.poses.txt"))), queries);
  ASSERT_EQ(RunWith(AddVerifyOptions, RunVerify,
                    {"--config", Preset("verify", "densepv"), "--dataset", dataset, "--candidates",
                     out("lr-rgbd.jsonl"), "-o", out("verified.txt")}),
            0);
  EXPECT_EQ(Names(ReadPoses(out("verified.txt"))), queries);
  EXPECT_EQ(ReadJsonLines(out("verified.details.jsonl"), kVerificationFormat).size(),
            queries.size());
  // The SparsePE pose is the usable candidate with the most inliers (else the SR pose); the
  // verified pose is one of the candidates' (else that pose). Accuracy on a real building is
  // the benchmark's business (bench/localize), on an easy case cli.indoor's.
  std::map<std::string, Rigid3d> best, verified, sr;
  for (const NamedPose& p : ReadPoses(out("lr-rgbd.poses.txt"))) best[p.name] = p.cam_from_world;
  for (const NamedPose& p : ReadPoses(out("verified.txt"))) verified[p.name] = p.cam_from_world;
  for (const NamedPose& p : ReadPoses(out("rerank.sr.txt"))) sr[p.name] = p.cam_from_world;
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
  // kapture's raw float32 depth (vloc-synth --depth-format kapture) reads as the PNG's
  // millimetres do, to their quantization.
  {
    const fs::path raw =
        MicroDataset("building", {"query/q0000.jpg"}, 2, synth::DepthFormat::kKapture);
    const KaptureDataset png_dataset = ReadKaptureDataset(data),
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
  // A candidates file of another kind is refused.
  EXPECT_THROW(RunWith(AddVerifyOptions, RunVerify,
                       {"--dataset", dataset, "--candidates", out("rerank.details.jsonl"), "-o",
                        out("bad.txt")}),
               Error);
}

}  // namespace
}  // namespace vloc
