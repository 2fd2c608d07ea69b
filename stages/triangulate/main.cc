#include "common/util/cli.h"
#include "stages/triangulate/triangulate.h"

int main(int argc, char** argv) {
  vloc::TriangulateOptions options;
  auto app = vloc::MakeStageApp(
      "vloc-triangulate",
      "Triangulate the database once, at its known poses, into a global 3D model with point "
      "descriptors (the 3D-structure-based baseline).");
  vloc::AddTriangulateOptions(*app, &options);
  return vloc::RunStage(*app, argc, argv, [&] {
    options.Check();
    return vloc::RunTriangulate(options, vloc::ResolvedOptions(*app));
  });
}
