#include "common/util/cli.h"
#include "stages/evaluate/evaluate.h"

int main(int argc, char** argv) {
  vloc::EvaluateOptions options;
  auto app = vloc::MakeStageApp(
      "vloc-evaluate",
      "Compare pose lists with reference poses: recall table, error curves, timings, report.");
  vloc::AddEvaluateOptions(*app, &options);
  return vloc::RunStage(*app, argc, argv, [&] {
    options.Check();
    return vloc::RunEvaluate(options, vloc::ResolvedOptions(*app));
  });
}
