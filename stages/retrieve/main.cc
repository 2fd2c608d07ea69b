#include "common/util/cli.h"
#include "stages/retrieve/retrieve.h"

int main(int argc, char** argv) {
  vloc::RetrieveOptions options;
  auto app = vloc::MakeStageApp(
      "vloc-retrieve", "Shortlist the top-N database images of each query by global descriptor.");
  vloc::AddRetrieveOptions(*app, &options);
  return vloc::RunStage(*app, argc, argv, [&] {
    options.Check();
    return vloc::RunRetrieve(options, vloc::ResolvedOptions(*app));
  });
}
