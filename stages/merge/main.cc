#include "common/util/cli.h"
#include "stages/merge/merge.h"

int main(int argc, char** argv) {
  vloc::MergeOptions options;
  auto app = vloc::MakeStageApp("vloc-merge", "Validate and merge the shard outputs of a stage.");
  vloc::AddMergeOptions(*app, &options);
  return vloc::RunStage(*app, argc, argv, [&] {
    options.Check();
    return vloc::RunMerge(options, vloc::ResolvedOptions(*app));
  });
}
