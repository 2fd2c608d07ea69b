#include "common/util/cli.h"
#include "stages/rerank/rerank.h"

int main(int argc, char** argv) {
  vloc::RerankOptions options;
  auto app = vloc::MakeStageApp(
      "vloc-rerank",
      "Verify each query's shortlist geometrically, re-rank by inliers, write NN and SR poses.");
  vloc::AddRerankOptions(*app, &options);
  return vloc::RunStage(*app, argc, argv, [&] {
    options.Check();
    return vloc::RunRerank(options, vloc::ResolvedOptions(*app));
  });
}
