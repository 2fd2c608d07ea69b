#include "common/util/cli.h"
#include "stages/extract/extract.h"

int main(int argc, char** argv) {
  vloc::ExtractOptions options;
  auto app = vloc::MakeStageApp(
      "vloc-extract",
      "Extract local features (SIFT/RootSIFT, PR-SIFT on panoramas, chunklet-SIFT, dense) or "
      "global descriptors (DenseVLAD, learned, BoW) for a dataset part.");
  vloc::AddExtractOptions(*app, &options);
  return vloc::RunStage(*app, argc, argv, [&] {
    options.Check();
    return vloc::RunExtract(options, vloc::ResolvedOptions(*app));
  });
}
