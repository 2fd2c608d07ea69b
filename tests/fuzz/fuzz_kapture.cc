// Fuzz target: the kapture text reader. The input is split at lines "----" into sensors.txt,
// rigs.txt, trajectories.txt, records_camera.txt, records_gnss.txt and records_depth.txt.
#include <cstddef>
#include <cstdint>
#include <string>

#include "common/io/kapture.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace vloc;
  static const char* kFiles[] = {"sensors.txt",        "rigs.txt",         "trajectories.txt",
                                 "records_camera.txt", "records_gnss.txt", "records_depth.txt"};
  const std::string text(reinterpret_cast<const char*>(data), size);
  const auto root = fuzz::Scratch() / "kapture";
  std::filesystem::remove_all(root);
  size_t start = 0;
  for (int part = 0; part < 6 && start <= text.size(); ++part) {
    size_t end = text.find("\n----\n", start);
    if (end == std::string::npos) end = text.size();
    const std::string body = text.substr(start, end - start);
    fuzz::WriteFile(root / "sensors" / kFiles[part], reinterpret_cast<const uint8_t*>(body.data()),
                    body.size());
    start = end + 6;
  }
  fuzz::ExpectOnlyVlocErrors([&] {
    const Kapture k = ReadKapture(root);
    for (const KaptureRecord& r : k.records_camera) k.SensorFromWorld(r.timestamp, r.device_id);
  });
  return 0;
}
