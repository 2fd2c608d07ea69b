#include "common/io/provenance.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>

#include "common/util/checksum.h"
#include "common/util/error.h"
#include "tests/support/temp_dir.h"

namespace vloc {
namespace {

TEST(Provenance, SidecarRecordsInputsCountsTimesAndMemory) {
  testing::TempDir dir;
  std::ofstream(dir / "input.txt") << "abc";
  Provenance provenance("vloc-test", {{"top_k", "50"}});
  const char* argv[] = {"vloc-test", "--top-k", "50"};
  provenance.SetCommandLine(3, argv);
  provenance.AddInput(dir / "input.txt");
  provenance.AddInput(dir.path());
  provenance.SetCount("queries", 12);
  provenance.AddPhaseSeconds("match", 0.5);
  provenance.AddPhaseSeconds("match", 0.25);
  std::ofstream(dir / "out.txt") << "result";
  provenance.AddOutput(dir / "out.txt");
  provenance.WriteFor(dir / "out.txt");

  const nlohmann::json json = ReadProvenance(dir / "out.txt.prov.json");
  EXPECT_EQ(json["format"], "vloc.provenance");
  EXPECT_EQ(json["version"], 1);
  EXPECT_EQ(json["tool"], "vloc-test");
  EXPECT_EQ(json["options"]["top_k"], "50");
  EXPECT_EQ(json["command_line"][1], "--top-k");
  EXPECT_EQ(json["inputs"][0]["bytes"], 3);
  EXPECT_EQ(json["inputs"][0]["checksum"], BytesChecksum("abc"));
  EXPECT_EQ(json["inputs"][1]["kind"], "directory");
  EXPECT_EQ(json["counts"]["queries"], 12);
  EXPECT_DOUBLE_EQ(json["phase_seconds"]["match"].get<double>(), 0.75);
  EXPECT_GE(json["wall_seconds"].get<double>(), 0.0);
  EXPECT_GT(json["peak_rss_bytes"].get<int64_t>(), 1 << 20);
  EXPECT_NE(json["vloc_version"].get<std::string>().find("vloc "), std::string::npos);
}

TEST(Provenance, CountsTheChildProcessesItWaitedFor) {
  testing::TempDir dir;
  Provenance provenance("vloc-test", nlohmann::json::object());
  // A child that touches a 64 MB buffer (dd reads into it), as a COLMAP run would.
  ASSERT_EQ(std::system("dd if=/dev/zero of=/dev/null bs=64M count=1 2>/dev/null"), 0);
  std::ofstream(dir / "out.txt") << "result";
  provenance.AddOutput(dir / "out.txt");
  provenance.WriteFor(dir / "out.txt");
  const nlohmann::json json = ReadProvenance(dir / "out.txt.prov.json");
  EXPECT_GT(json["children_peak_rss_bytes"].get<int64_t>(), 60ll << 20);
  EXPECT_GE(json["children_cpu_seconds"].get<double>(), 0.0);
}

TEST(Provenance, MissingInputIsAnError) {
  Provenance provenance("vloc-test", nlohmann::json::object());
  EXPECT_THROW(provenance.AddInput("/nonexistent/input"), Error);
}

TEST(Checksum, FileAndBytesAgreeAndDiffer) {
  testing::TempDir dir;
  std::ofstream(dir / "a") << "hello";
  EXPECT_EQ(FileChecksum(dir / "a"), BytesChecksum("hello"));
  EXPECT_NE(BytesChecksum("hello"), BytesChecksum("hellp"));
  EXPECT_EQ(BytesChecksum("").substr(0, 9), "xxh3-128:");
  EXPECT_EQ(BytesChecksum("").size(), 9u + 32u);
}

}  // namespace
}  // namespace vloc
