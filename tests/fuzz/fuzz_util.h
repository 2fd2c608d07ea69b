#pragma once
// Helpers for the libFuzzer targets of vloc's artifact readers (docs/RELIABILITY.md, "Fuzzing").
// Readers take paths, so each input is written to a file in a per-process scratch folder.
// A reader may refuse an input only by throwing vloc::Error (the one-line error of every
// stage); any other exception escaping it, a crash, a leak or a hang is a finding.

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>

#include "common/util/error.h"

namespace vloc::fuzz {

inline const std::filesystem::path& Scratch() {
  static const std::filesystem::path dir = [] {
    const char* tmp = std::getenv("TMPDIR");
    std::filesystem::path d = std::filesystem::path(tmp != nullptr ? tmp : "/tmp") /
                              ("vloc-fuzz-" + std::to_string(getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  return dir;
}

inline std::filesystem::path WriteFile(const std::filesystem::path& path, const uint8_t* data,
                                       size_t size) {
  std::filesystem::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  return path;
}

// Runs `read`; vloc::Error is an accepted refusal, any other exception aborts (a finding).
template <typename F>
void ExpectOnlyVlocErrors(F read) {
  try {
    read();
  } catch (const vloc::Error&) {
  } catch (const std::exception& e) {
    std::fprintf(stderr, "reader threw a non-vloc exception: %s\n", e.what());
    std::abort();
  }
}

}  // namespace vloc::fuzz
