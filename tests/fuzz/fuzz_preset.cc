// Fuzz target: TOML presets (--config) as every stage parses them (CLI11's reader plus vloc's
// unknown-key check), on a stage-like app with typed options.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "common/util/cli.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace vloc;
  const auto path = fuzz::WriteFile(fuzz::Scratch() / "preset.toml", data, size);
  int count = 0;
  double ratio = 0;
  std::string name;
  std::vector<double> thresholds;
  bool flag = false;
  Shard shard;
  auto app = MakeStageApp("vloc-fuzz", "fuzz");
  app->add_option("--count", count, "count");
  app->add_option("--ratio", ratio, "ratio");
  app->add_option("--name", name, "name");
  app->add_option("--thresholds", thresholds, "thresholds");
  app->add_flag("--flag", flag, "flag");
  AddShardOption(*app, &shard);
  std::string arg0 = "vloc-fuzz", arg1 = "--config", arg2 = path.string();
  char* argv[] = {arg0.data(), arg1.data(), arg2.data()};
  RunStage(*app, 3, argv, [] { return 0; });  // refusals are one line on stderr, never a crash
  return 0;
}
