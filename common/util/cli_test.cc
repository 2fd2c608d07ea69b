#include "common/util/cli.h"

#include <gtest/gtest.h>

#include <fstream>

#include "common/util/error.h"
#include "common/util/signals.h"
#include "tests/support/temp_dir.h"

namespace vloc {
namespace {

struct ToyOptions {
  int count = 3;
  std::string name = "x";
  Shard shard;
  bool fast = false;
  void Check() const { CheckOption(count > 0, "--count must be positive"); }
};

int RunToy(std::vector<std::string> args, ToyOptions* options, nlohmann::json* resolved) {
  auto app = MakeStageApp("vloc-toy", "toy");
  app->add_option("--count", options->count, "count")->capture_default_str();
  app->add_option("--name", options->name, "name")->capture_default_str();
  app->add_flag("--fast", options->fast, "fast");
  AddShardOption(*app, &options->shard);
  std::vector<char*> argv;
  args.insert(args.begin(), "vloc-toy");
  for (std::string& a : args) argv.push_back(a.data());
  return RunStage(*app, static_cast<int>(argv.size()), argv.data(), [&] {
    options->Check();
    *resolved = ResolvedOptions(*app);
    return kExitOk;
  });
}

TEST(Cli, ResolvedOptionsIncludeDefaultsAndGivenValues) {
  ToyOptions options;
  nlohmann::json resolved;
  EXPECT_EQ(RunToy({"--count", "5", "--shard", "1/4"}, &options, &resolved), kExitOk);
  EXPECT_EQ(options.count, 5);
  EXPECT_EQ(options.shard.ToString(), "1/4");
  EXPECT_EQ(resolved["count"], "5");
  EXPECT_EQ(resolved["name"], "x");
  EXPECT_EQ(resolved["shard"], "1/4");
  EXPECT_FALSE(resolved.contains("help"));
  EXPECT_EQ(resolved["fast"], false);
  EXPECT_EQ(RunToy({"--fast"}, &options, &resolved), kExitOk);
  EXPECT_EQ(resolved["fast"], true);
}

TEST(Cli, ExitCodes) {
  ToyOptions options;
  nlohmann::json resolved;
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(RunToy({"--count", "0"}, &options, &resolved), kExitUsageError);
  EXPECT_EQ(RunToy({"--nonsense"}, &options, &resolved), kExitUsageError);
  EXPECT_EQ(RunToy({"--shard", "9/4"}, &options, &resolved), kExitUsageError);
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("vloc-toy: error: --count must be positive"), std::string::npos) << err;
  EXPECT_NE(err.find("invalid shard '9/4'"), std::string::npos) << err;
}

TEST(Cli, RuntimeErrorIsExitOne) {
  auto app = MakeStageApp("vloc-toy", "toy");
  char name[] = "vloc-toy";
  char* argv[] = {name};
  ::testing::internal::CaptureStderr();
  const int code = RunStage(*app, 1, argv, []() -> int { throw Error("disk on fire"); });
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(code, kExitRuntimeError);
  EXPECT_EQ(err, "vloc-toy: error: disk on fire\n");
}

TEST(Cli, ConfigPresetSetsOptionsAndCommandLineWins) {
  testing::TempDir dir;
  std::ofstream(dir / "preset.toml") << "count = 7\nname = \"preset\"\n";
  ToyOptions options;
  nlohmann::json resolved;
  EXPECT_EQ(
      RunToy({"--config", (dir / "preset.toml").string(), "--name", "cli"}, &options, &resolved),
      kExitOk);
  EXPECT_EQ(options.count, 7);
  EXPECT_EQ(options.name, "cli");
}

TEST(Cli, UnknownPresetKeyIsAUsageErrorListingTheKnownKeys) {
  testing::TempDir dir;
  std::ofstream(dir / "typo.toml") << "count = 7\nnmae = \"typo\"\n";
  ToyOptions options;
  nlohmann::json resolved;
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(RunToy({"--config", (dir / "typo.toml").string()}, &options, &resolved),
            kExitUsageError);
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("typo.toml: unknown key 'nmae' (known keys: log-level, count, name, fast, "
                     "shard)"),
            std::string::npos)
      << err;
}

TEST(Cli, CommandLineIsKeptForProvenanceAndSignalsGiveTheirExitCode) {
  ToyOptions options;
  nlohmann::json resolved;
  EXPECT_EQ(RunToy({"--count", "4"}, &options, &resolved), kExitOk);
  EXPECT_EQ(StageCommandLine(), (std::vector<std::string>{"vloc-toy", "--count", "4"}));
  auto app = MakeStageApp("vloc-toy", "toy");
  char name[] = "vloc-toy";
  char* argv[] = {name};
  ::testing::internal::CaptureStderr();
  const int code =
      RunStage(*app, 1, argv, []() -> int { throw Interrupted(15, "signal 15 after 3 items"); });
  EXPECT_EQ(::testing::internal::GetCapturedStderr(),
            "vloc-toy: stopped: signal 15 after 3 items\n");
  EXPECT_EQ(code, 143);
}

}  // namespace
}  // namespace vloc
