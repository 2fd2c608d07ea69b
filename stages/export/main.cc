#include "common/util/cli.h"
#include "stages/export/export.h"

int main(int argc, char** argv) {
  vloc::ExportOptions options;
  auto app = vloc::MakeStageApp(
      "vloc-export", "Write poses as another tool reads them (the LTVL benchmark's submission).");
  vloc::AddExportOptions(*app, &options);
  return vloc::RunStage(*app, argc, argv, [&] {
    options.Check();
    return vloc::RunExport(options, vloc::ResolvedOptions(*app));
  });
}
