#include "common/util/cli.h"
#include "stages/local_reconstruct/local_reconstruct.h"

int main(int argc, char** argv) {
  vloc::LocalReconstructOptions options;
  auto app = vloc::MakeStageApp(
      "vloc-local-reconstruct",
      "Reconstruct each query's neighbourhood with COLMAP (SfM, or SfM with known poses).");
  vloc::AddLocalReconstructOptions(*app, &options);
  return vloc::RunStage(*app, argc, argv, [&] {
    options.Check();
    return vloc::RunLocalReconstruct(options, vloc::ResolvedOptions(*app));
  });
}
