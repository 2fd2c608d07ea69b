#include "common/util/cli.h"
#include "stages/geo_register/geo_register.h"

int main(int argc, char** argv) {
  vloc::GeoRegisterStageOptions options;
  auto app = vloc::MakeStageApp(
      "vloc-geo-register",
      "Register local models to the geo frame (5DoF/7DoF LO-RANSAC) and write the poses.");
  vloc::AddGeoRegisterOptions(*app, &options);
  return vloc::RunStage(*app, argc, argv, [&] {
    options.Check();
    return vloc::RunGeoRegister(options, vloc::ResolvedOptions(*app));
  });
}
