#include "common/util/cli.h"
#include "stages/train/train.h"

int main(int argc, char** argv) {
  vloc::TrainOptions options;
  auto app = vloc::MakeStageApp(
      "vloc-train",
      "Train a DenseVLAD model (codebook + PCA whitening), a BoW vocabulary or an RCA "
      "covariance on database images.");
  vloc::AddTrainOptions(*app, &options);
  return vloc::RunStage(*app, argc, argv, [&] {
    options.Check();
    return vloc::RunTrain(options, vloc::ResolvedOptions(*app));
  });
}
