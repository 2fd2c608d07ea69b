// Reproduces OpenImageIO 2.4's JPEG open race (upstream issue #3756, docs/THREADS.md) and
// measures what vloc's guard costs:
//
//   bench_oiio_open_race MODE THREADS ROUNDS IMAGE...
//     MODE unguarded   OIIO::ImageInput::open + read_image from every thread, no lock
//                      (what vloc did before; expected to crash now and then)
//     MODE locked-open the same OIIO calls with a lock around ImageInput::open only: the
//                      cost of the lock alone
//     MODE guarded     vloc::ReadImage (the open behind image_io.cc's lock, decoding in
//                      parallel, then the copy into an RGB cv::Mat)
//
// Prints "reads N seconds S images/s R". bench/image/run.sh runs it many times per mode and
// counts the crashed runs.

#include <OpenImageIO/imageio.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "common/image/image_io.h"

namespace {

std::mutex open_mutex;

// OIIO's open and decode, with or without a lock around the open (what image_io.cc does).
bool ReadRaw(const std::string& path, bool lock_open) {
  std::unique_ptr<OIIO::ImageInput> input;
  if (lock_open) {
    std::lock_guard<std::mutex> lock(open_mutex);
    input = OIIO::ImageInput::open(path);
  } else {
    input = OIIO::ImageInput::open(path);
  }
  if (!input) return false;
  const OIIO::ImageSpec& spec = input->spec();
  std::vector<unsigned char> pixels(static_cast<size_t>(spec.width) * spec.height * spec.nchannels);
  const bool ok = input->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::UINT8, pixels.data());
  input->close();
  return ok;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 5) {
    std::fprintf(stderr, "usage: %s guarded|unguarded THREADS ROUNDS IMAGE...\n", argv[0]);
    return 2;
  }
  const std::string mode = argv[1];
  const int threads = std::atoi(argv[2]), rounds = std::atoi(argv[3]);
  std::vector<std::string> images(argv + 4, argv + argc);
  if ((mode != "guarded" && mode != "unguarded" && mode != "locked-open") || threads < 1 ||
      rounds < 1) {
    std::fprintf(stderr, "bad arguments\n");
    return 2;
  }
  const auto start = std::chrono::steady_clock::now();
  std::vector<std::thread> workers;
  std::vector<int> failures(threads, 0);
  for (int t = 0; t < threads; ++t) {
    workers.emplace_back([&, t] {
      for (int r = 0; r < rounds; ++r) {
        const std::string& path = images[(t + r) % images.size()];
        if (mode == "unguarded" || mode == "locked-open") {
          failures[t] += !ReadRaw(path, mode == "locked-open");
        } else {
          failures[t] += vloc::ReadImage(path).empty();
        }
      }
    });
  }
  for (std::thread& w : workers) w.join();
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  int failed = 0;
  for (int f : failures) failed += f;
  const int reads = threads * rounds;
  std::printf("reads %d failed %d seconds %.3f images/s %.1f\n", reads, failed, seconds,
              reads / seconds);
  return failed ? 1 : 0;
}
