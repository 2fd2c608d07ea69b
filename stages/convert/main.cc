#include "common/util/cli.h"
#include "stages/convert/convert.h"

int main(int argc, char** argv) {
  vloc::ConvertOptions options;
  auto app = vloc::MakeStageApp(
      "vloc-convert", "Features between vloc's HDF5 files and kapture's reconstruction/ folder.");
  vloc::AddConvertOptions(*app, &options);
  return vloc::RunStage(*app, argc, argv, [&] {
    options.Check();
    return vloc::RunConvert(options, vloc::ResolvedOptions(*app));
  });
}
