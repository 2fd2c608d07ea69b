// In-process tests of every Run<Stage> (the functions the thin main.cc files call), chained as
// the pipelines chain them, on micro datasets (tests/support/micro_dataset.h): the options are
// parsed from the same presets the pipelines use, each stage's outputs are read back and
// checked, and each stage meets one bad input. The shell tests in tests/cli run the binaries.
// The outdoor chain's local-reconstruction checks are in local_reconstruct_checks.cc.
#include <fstream>

#include <gtest/gtest.h>

#include "common/eval/pose_eval.h"
#include "common/io/features_h5.h"
#include "common/matching/mahalanobis.h"
#include "common/io/format.h"
#include "common/image/image_io.h"
#include "common/io/kapture.h"
#include "common/io/provenance.h"
#include "common/io/text_artifacts.h"
#include "common/util/cli.h"
#include "common/util/error.h"
#include "stages/convert/convert.h"
#include "stages/evaluate/evaluate.h"
#include "stages/export/export.h"
#include "stages/extract/extract.h"
#include "stages/local_reconstruct/local_reconstruct.h"
#include "stages/merge/merge.h"
#include "stages/rerank/rerank.h"
#include "stages/retrieve/retrieve.h"
#include "stages/train/train.h"
#include "stages/verify/verify.h"
#include "tests/stages/local_reconstruct_checks.h"
#include "tests/stages/stage_tests.h"
#include "tests/support/micro_dataset.h"
#include "tests/support/temp_dir.h"

namespace vloc::stage_tests {
namespace {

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
}  // namespace vloc::stage_tests
