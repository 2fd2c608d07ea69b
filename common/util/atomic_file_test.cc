#include "common/util/atomic_file.h"

#include <gtest/gtest.h>

#include <fstream>

#include "common/util/error.h"
#include "tests/support/temp_dir.h"

namespace vloc {
namespace {

TEST(AtomicFile, WritesCompleteFile) {
  testing::TempDir dir;
  WriteTextFileAtomic(dir / "out.txt", [](std::ostream& out) { out << "hello\n"; });
  EXPECT_EQ(ReadTextFile(dir / "out.txt"), "hello\n");
  EXPECT_EQ(testing::CountEntries(dir.path()), 1);
}

TEST(AtomicFile, ThrowingWriterLeavesNothing) {
  testing::TempDir dir;
  EXPECT_THROW(WriteTextFileAtomic(dir / "out.txt",
                                   [](std::ostream& out) {
                                     out << "partial";
                                     throw Error("writer failed");
                                   }),
               Error);
  EXPECT_FALSE(std::filesystem::exists(dir / "out.txt"));
  EXPECT_EQ(testing::CountEntries(dir.path()), 0) << "no temporary left behind";
}

TEST(AtomicFile, ThrowingWriterKeepsPreviousVersion) {
  testing::TempDir dir;
  WriteTextFileAtomic(dir / "out.txt", [](std::ostream& out) { out << "v1"; });
  EXPECT_THROW(WriteTextFileAtomic(dir / "out.txt",
                                   [](std::ostream& out) {
                                     out << "v2 partial";
                                     throw Error("fail");
                                   }),
               Error);
  EXPECT_EQ(ReadTextFile(dir / "out.txt"), "v1");
}

TEST(AtomicFile, ResumableTemporarySurvivesWithoutCommit) {
  testing::TempDir dir;
  {
    AtomicFile file(dir / "features.h5", AtomicFile::Kind::kResumable);
    EXPECT_EQ(file.temp_path(), dir / "features.h5.partial");
    std::ofstream(file.temp_path()) << "x";
  }
  EXPECT_TRUE(std::filesystem::exists(dir / "features.h5.partial"));
  EXPECT_FALSE(std::filesystem::exists(dir / "features.h5"));
  AtomicFile again(dir / "features.h5", AtomicFile::Kind::kResumable);
  again.Commit();
  EXPECT_TRUE(std::filesystem::exists(dir / "features.h5"));
  EXPECT_FALSE(std::filesystem::exists(dir / "features.h5.partial"));
}

TEST(AtomicFile, StaleTemporariesOfKilledWritersAreRemoved) {
  testing::TempDir dir;
  std::filesystem::create_directories(dir / "a/b");
  std::ofstream(dir / "a/b/.img.jpg.tmp.1234.7") << "torn";
  std::ofstream(dir / "a/img.jpg") << "complete";
  std::ofstream(dir / ".hidden") << "not a temporary";
  EXPECT_EQ(RemoveStaleTemporaries(dir.path()), 1);
  EXPECT_TRUE(std::filesystem::exists(dir / "a/img.jpg"));
  EXPECT_TRUE(std::filesystem::exists(dir / ".hidden"));
  EXPECT_FALSE(std::filesystem::exists(dir / "a/b/.img.jpg.tmp.1234.7"));
}

TEST(AtomicFile, CommitWithoutWriteFails) {
  testing::TempDir dir;
  AtomicFile file(dir / "a" / "b.txt");
  EXPECT_THROW(file.Commit(), Error);
  EXPECT_TRUE(std::filesystem::is_directory(dir / "a")) << "parent created";
}

TEST(AtomicFile, ReadMissingFileNamesIt) {
  try {
    ReadTextFile("/nonexistent/vloc.txt");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/vloc.txt"), std::string::npos);
  }
}

}  // namespace
}  // namespace vloc
