#pragma once
// The outdoor chain's local-reconstruction checks (local_reconstruct_checks.cc), in the order
// Stages.OutdoorChain runs them: each reads the chain's artifacts of the checks before it (the
// re-ranked shortlist, its matches and SR poses; lr-sfm.jsonl; the global model).
#include "tests/stages/stage_tests.h"

namespace vloc::stage_tests {

void CheckLocalReconstructAndGeoRegister(const Chain& c);
void CheckP3pRegistrarAndGeoRegistration(const Chain& c);
void CheckViewSynthesisRetry(const Chain& c);
void CheckNoisyDatabasePoses(const Chain& c);
void CheckAccelerometerGravity(const Chain& c);
void CheckGlobalModel(const Chain& c);
void CheckSavedModelIndex(const Chain& c);

}  // namespace vloc::stage_tests
