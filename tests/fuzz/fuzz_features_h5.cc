// Fuzz target: HDF5 artifacts (local features with their chunklet variation, global features,
// matches) as vloc reads them:
// open, check the stamp, list the items and read each one.
#include <cstddef>
#include <cstdint>

#include "common/io/features_h5.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace vloc;
  const auto path = fuzz::WriteFile(fuzz::Scratch() / "artifact.h5", data, size);
  fuzz::ExpectOnlyVlocErrors([&] {
    const H5File file(path, H5File::Mode::kRead);
    const FormatId& format = DetectArtifactFormat(file);
    const std::string name = format.name;
    if (name == kLocalFeaturesFormat.name) {
      for (const std::string& image : ListLocalFeatureImages(file)) {
        ReadLocalFeatures(file, image);
        if (HasDescriptorVariation(file, image)) ReadDescriptorVariation(file, image);  // chunklets
      }
    } else if (name == kGlobalFeaturesFormat.name) {
      for (const std::string& image : ListGlobalDescriptorImages(file))
        ReadGlobalDescriptor(file, image);
    } else if (name == kMatchesFormat.name) {
      for (const std::string& pair : file.GroupsWithDataset("matches0")) {
        std::vector<uint64_t> dims;
        file.ReadInt32(pair + "/matches0", &dims);
      }
    }
  });
  return 0;
}
