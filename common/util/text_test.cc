#include "common/util/text.h"

#include <gtest/gtest.h>

#include <fstream>

#include "common/util/error.h"
#include "tests/support/temp_dir.h"

namespace vloc {
namespace {

TEST(Text, SplitCsvIgnoresSpacesAroundCommas) {
  EXPECT_EQ(SplitCsv("cam01, Hero7 ,camera,  PINHOLE"),
            (std::vector<std::string>{"cam01", "Hero7", "camera", "PINHOLE"}));
  EXPECT_EQ(SplitCsv("phone01wifi, , wifi"), (std::vector<std::string>{"phone01wifi", "", "wifi"}));
}

TEST(Text, SplitWhitespace) {
  EXPECT_EQ(SplitWhitespace("  a \t b  c\r"), (std::vector<std::string>{"a", "b", "c"}));
  EXPECT_TRUE(SplitWhitespace("   ").empty());
}

TEST(Text, FormatDoubleRoundTrips) {
  for (double v : {0.1, -1e-300, 2435.38, 1.0 / 3.0, 6e23, 0.0}) {
    EXPECT_EQ(std::stod(FormatDouble(v)), v);
  }
  EXPECT_EQ(FormatDouble(0.5), "0.5");
}

TEST(Text, LineReaderReportsLineNumbers) {
  testing::TempDir dir;
  std::ofstream(dir / "f.txt") << "# comment\n\n1.5\nabc\n";
  LineReader reader(dir / "f.txt");
  std::string line;
  ASSERT_TRUE(reader.NextData(&line));
  EXPECT_EQ(reader.line_number(), 3u);
  EXPECT_EQ(reader.ParseDouble(line, "value"), 1.5);
  ASSERT_TRUE(reader.NextData(&line));
  try {
    reader.ParseDouble(line, "value");
    FAIL();
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("f.txt:4:"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(reader.NextData(&line));
}

TEST(Text, ParseRejectsPartialAndNonFinite) {
  testing::TempDir dir;
  std::ofstream(dir / "f.txt") << "x\n";
  LineReader reader(dir / "f.txt");
  EXPECT_THROW(reader.ParseDouble("1.5x", "v"), FormatError);
  EXPECT_THROW(reader.ParseDouble("nan", "v"), FormatError);
  EXPECT_THROW(reader.ParseDouble("", "v"), FormatError);
  EXPECT_THROW(reader.ParseUint32("-1", "v"), FormatError);
  EXPECT_THROW(reader.ParseUint32("4294967296", "v"), FormatError);
  EXPECT_EQ(reader.ParseUint32("4294967295", "v"), 4294967295u);
}

}  // namespace
}  // namespace vloc
