#include "stages/dataset_info/dataset_info.h"

#include "common/util/cli.h"

int main(int argc, char** argv) {
  vloc::DatasetInfoOptions options;
  auto app = vloc::MakeStageApp(
      "vloc-dataset-info",
      "Summarize a kapture localization dataset: sensors, records, poses, geotags, depth.");
  vloc::AddDatasetInfoOptions(*app, &options);
  return vloc::RunStage(*app, argc, argv, [&] {
    options.Check();
    return vloc::RunDatasetInfo(options, vloc::ResolvedOptions(*app));
  });
}
