// Fuzz target: vloc's text artifact readers — pairs, poses, JSON lines (local models, pose
// candidates), JSON artifacts (geo_origin.json, provenance), reference points. The first byte
// picks the reader.
#include <cstddef>
#include <cstdint>

#include "common/io/format.h"
#include "common/io/kapture.h"
#include "common/io/provenance.h"
#include "common/io/text_artifacts.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace vloc;
  if (size == 0) return 0;
  const uint8_t which = data[0] % 7;
  const auto path = fuzz::WriteFile(fuzz::Scratch() / "artifact", data + 1, size - 1);
  fuzz::ExpectOnlyVlocErrors([&] {
    switch (which) {
      case 0: {
        for (const RetrievalPair& p : ReadPairs(path)) (void)p.score;
        break;
      }
      case 1: {
        for (const NamedPose& p : ReadPoses(path)) (void)p.cam_from_world.rotation.norm();
        break;
      }
      case 2:
        ReadJsonLines(path, kLocalModelsFormat);
        break;
      case 3:
        ReadJsonLines(path, kPoseCandidatesFormat);
        break;
      case 4:
        ReadGeoOrigin(path);
        break;
      case 5:
        ReadProvenance(path);
        break;
      default:
        for (const auto& [name, points] : ReadReferencePoints(path)) (void)points.size();
    }
  });
  return 0;
}
