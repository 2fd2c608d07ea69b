#include "common/io/text_artifacts.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>

#include "common/util/error.h"
#include "tests/support/errors.h"
#include "tests/support/temp_dir.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

using testing::ErrorOf;

TEST(Pairs, RoundTripWithAndWithoutScores) {
  testing::TempDir dir;
  const std::vector<RetrievalPair> pairs = {{"query/q1.jpg", "db/a.jpg", 0.875},
                                            {"query/q1.jpg", "db/b.jpg", NAN}};
  WritePairs(dir / "pairs.txt", pairs);
  const auto back = ReadPairs(dir / "pairs.txt");
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[0].database, "db/a.jpg");
  EXPECT_EQ(back[0].score, 0.875);
  EXPECT_TRUE(std::isnan(back[1].score));
}

TEST(Pairs, ReadsHlocPairsWithoutHeader) {
  testing::TempDir dir;
  std::ofstream(dir / "pairs.txt") << "q.jpg db1.jpg\nq.jpg db2.jpg\n";
  EXPECT_EQ(ReadPairs(dir / "pairs.txt").size(), 2u);
}

// kapture-localization's pairsfile, as its tools write it.
TEST(Pairs, ReadsKapturePairsfiles) {
  testing::TempDir dir;
  std::ofstream(dir / "pairs.txt") << "# kapture format: 1.1\n# query_image, map_image, score\n"
                                      "query/q.jpg, mapping/a.jpg, 0.75\n"
                                      "query/q.jpg,mapping/b.jpg\n";
  const auto pairs = ReadPairs(dir / "pairs.txt");
  ASSERT_EQ(pairs.size(), 2u);
  EXPECT_EQ(pairs[0].query, "query/q.jpg");
  EXPECT_EQ(pairs[0].database, "mapping/a.jpg");
  EXPECT_EQ(pairs[0].score, 0.75);
  EXPECT_EQ(pairs[1].database, "mapping/b.jpg");
}

// The hloc style is what hloc's parse_retrieval reads: every line exactly `q r` (it splits each
// line on whitespace into two names, and has no comment syntax).
TEST(Pairs, HlocStyleIsTwoColumnsOnly) {
  testing::TempDir dir;
  WritePairs(dir / "pairs.txt",
             {{"query/q1.jpg", "db/a.jpg", 0.875}, {"query/q1.jpg", "db/b.jpg", 3}},
             PairsStyle::kHloc);
  std::ifstream in(dir / "pairs.txt");
  std::string line;
  int lines = 0;
  while (std::getline(in, line)) {
    ++lines;
    EXPECT_EQ(std::count(line.begin(), line.end(), ' '), 1) << line;
    EXPECT_NE(line[0], '#') << line;
  }
  EXPECT_EQ(lines, 2);
  EXPECT_EQ(ReadPairs(dir / "pairs.txt")[1].database, "db/b.jpg");
  EXPECT_THROW(FromName(PairsStyleNames(), "colmap", "--pairs-format"), UsageError);
}

// kapture-localization's pairsfile (kapture_format.adoc, "Pairsfile"): comment lines, then
// "query_image, mapping_image, score"; read back by vloc as it reads kapture's own.
TEST(Pairs, KaptureStyleIsAPairsfile) {
  testing::TempDir dir;
  WritePairs(dir / "pairs.txt",
             {{"query/q1.jpg", "db/a.jpg", 0.875}, {"query/q1.jpg", "db/b.jpg", NAN}},
             PairsStyle::kKapture);
  std::ifstream in(dir / "pairs.txt");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(text,
            "# kapture format: 1.1\n# query_image, map_image, score\n"
            "query/q1.jpg, db/a.jpg, 0.875\nquery/q1.jpg, db/b.jpg, 0\n");
  const std::vector<RetrievalPair> back = ReadPairs(dir / "pairs.txt");
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[0].database, "db/a.jpg");
  EXPECT_DOUBLE_EQ(back[0].score, 0.875);
}

TEST(Pairs, RejectsFutureVersionWrongFormatAndMalformedLines) {
  testing::TempDir dir;
  std::ofstream(dir / "future.txt") << "# vloc format: vloc.pairs 2\nq d 1\n";
  EXPECT_NE(ErrorOf([&] { ReadPairs(dir / "future.txt"); }).find("version 2 is newer"),
            std::string::npos);
  std::ofstream(dir / "poses.txt") << "# vloc format: vloc.poses 1\n";
  EXPECT_NE(ErrorOf([&] { ReadPairs(dir / "poses.txt"); }).find("is a 'vloc.poses' artifact"),
            std::string::npos);
  std::ofstream(dir / "bad.txt") << "# vloc format: vloc.pairs 1\nq d 1\nq\n";
  EXPECT_NE(ErrorOf([&] { ReadPairs(dir / "bad.txt"); }).find("bad.txt:3:"), std::string::npos);
  std::ofstream(dir / "badscore.txt") << "q d high\n";
  EXPECT_NE(ErrorOf([&] { ReadPairs(dir / "badscore.txt"); }).find("badscore.txt:1: score"),
            std::string::npos);
  EXPECT_THROW(WritePairs(dir / "x.txt", {{"has space.jpg", "d.jpg", 1}}), Error);
  EXPECT_FALSE(fs::exists(dir / "x.txt"));
}

TEST(Poses, RoundTripIsExactAndBenchmarkFormat) {
  testing::TempDir dir;
  const Rigid3d pose(Eigen::Quaterniond(0.9, 0.1, -0.3, 0.2).normalized(), {1.5, -2.25, 1e-7});
  WritePoses(dir / "poses.txt", {{"query/q1.jpg", pose}});
  const auto back = ReadPoses(dir / "poses.txt");
  ASSERT_EQ(back.size(), 1u);
  EXPECT_EQ(back[0].name, "query/q1.jpg");
  EXPECT_LT((back[0].cam_from_world.ToMatrix() - pose.ToMatrix()).norm(), 1e-15);
  WritePoses(dir / "submission.txt", {{"q1.jpg", Rigid3d()}}, /*header=*/false);
  std::ifstream in(dir / "submission.txt");
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "q1.jpg 1 0 0 0 0 0 0");
  EXPECT_EQ(ReadPoses(dir / "submission.txt").size(), 1u);
}

TEST(Poses, MalformedLinesHaveLineNumbers) {
  testing::TempDir dir;
  std::ofstream(dir / "p.txt") << "a 1 0 0 0 0 0 0\nb 1 0 0 0 0 0\n";
  EXPECT_NE(ErrorOf([&] { ReadPoses(dir / "p.txt"); }).find("p.txt:2: expected"),
            std::string::npos);
  std::ofstream(dir / "z.txt") << "a 0 0 0 0 0 0 0\n";
  EXPECT_NE(ErrorOf([&] { ReadPoses(dir / "z.txt"); }).find("z.txt:1: invalid quaternion"),
            std::string::npos);
}

TEST(JsonLines, WriteCommitRead) {
  testing::TempDir dir;
  JsonLinesWriter writer(dir / "details.jsonl", kQueryDetailsFormat, false);
  writer.Append({{"name", "q1"}, {"inliers", 42}});
  writer.Append({{"name", "q2"}, {"fallback", "sr_pose"}});
  EXPECT_FALSE(fs::exists(dir / "details.jsonl"));
  writer.Commit();
  const auto records = ReadJsonLines(dir / "details.jsonl", kQueryDetailsFormat);
  ASSERT_EQ(records.size(), 2u);
  EXPECT_EQ(records[0]["inliers"], 42);
  EXPECT_EQ(records[1]["fallback"], "sr_pose");
}

TEST(JsonLines, ResumeDropsTornLastLine) {
  testing::TempDir dir;
  {
    JsonLinesWriter writer(dir / "d.jsonl", kQueryDetailsFormat, true);
    writer.Append({{"name", "q1"}});
    writer.Append({{"name", "q2"}});
  }
  {  // A kill in the middle of a line.
    std::ofstream torn(dir / "d.jsonl.partial", std::ios::app);
    torn << R"({"name": "q3", "inli)";
  }
  JsonLinesWriter writer(dir / "d.jsonl", kQueryDetailsFormat, true);
  EXPECT_EQ(writer.done(), (std::set<std::string>{"q1", "q2"}));
  writer.Append({{"name", "q3"}});
  writer.Commit();
  const auto records = ReadJsonLines(dir / "d.jsonl", kQueryDetailsFormat);
  ASSERT_EQ(records.size(), 3u);
  EXPECT_EQ(records[2]["name"], "q3");
}

TEST(JsonLines, RejectsMissingHeaderAndBadLines) {
  testing::TempDir dir;
  std::ofstream(dir / "a.jsonl") << "{\"name\": \"q1\"}\n";
  EXPECT_THROW(ReadJsonLines(dir / "a.jsonl", kQueryDetailsFormat), FormatError);
  std::ofstream(dir / "b.jsonl")
      << "{\"format\": \"vloc.query_details\", \"version\": 1}\n{\"a\": 1}\n{oops\n";
  EXPECT_NE(
      ErrorOf([&] { ReadJsonLines(dir / "b.jsonl", kQueryDetailsFormat); }).find("b.jsonl:3:"),
      std::string::npos);
  std::ofstream(dir / "c.jsonl") << "{\"format\": \"vloc.query_details\", \"version\": 3}\n";
  EXPECT_NE(ErrorOf([&] { ReadJsonLines(dir / "c.jsonl", kQueryDetailsFormat); }).find("newer"),
            std::string::npos);
}

}  // namespace
}  // namespace vloc
