#include "common/util/cli.h"
#include "stages/synth/synth.h"

int main(int argc, char** argv) {
  vloc::synth::SynthOptions options;
  auto app = vloc::MakeStageApp("vloc-synth",
                                "Generate a synthetic kapture localization dataset (city, street, "
                                "building, panoramas or slants) with exact "
                                "ground truth.");
  vloc::synth::AddSynthOptions(*app, &options);
  return vloc::RunStage(*app, argc, argv, [&] {
    options.ResolveSceneDefaults();
    options.Check();
    return vloc::synth::RunSynth(options, vloc::ResolvedOptions(*app));
  });
}
