#include "common/util/cli.h"
#include "stages/verify/verify.h"

int main(int argc, char** argv) {
  vloc::VerifyStageOptions options;
  auto app = vloc::MakeStageApp(
      "vloc-verify",
      "Pose verification by view synthesis (DensePV): render each pose candidate's database "
      "scan into the query camera and keep the candidate whose rendering matches best.");
  vloc::AddVerifyOptions(*app, &options);
  return vloc::RunStage(*app, argc, argv, [&] {
    options.Check();
    return vloc::RunVerify(options, vloc::ResolvedOptions(*app));
  });
}
