#include "common/util/checksum.h"

#include <xxhash.h>

#include <cstdio>
#include <fstream>
#include <memory>
#include <vector>

#include "common/util/error.h"

namespace vloc {
namespace {

std::string Encode(XXH128_hash_t hash) {
  char hex[33];
  std::snprintf(hex, sizeof(hex), "%016llx%016llx", static_cast<unsigned long long>(hash.high64),
                static_cast<unsigned long long>(hash.low64));
  return std::string("xxh3-128:") + hex;
}

}  // namespace

std::string FileChecksum(const std::filesystem::path& path) { return FileChecksumFrom(path, 0); }

std::string FileChecksumFrom(const std::filesystem::path& path, uint64_t offset) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string() + ": cannot open to checksum");
  in.seekg(static_cast<std::streamoff>(offset));
  if (!in) throw Error(path.string() + ": shorter than " + std::to_string(offset) + " bytes");
  std::unique_ptr<XXH3_state_t, decltype(&XXH3_freeState)> state(XXH3_createState(),
                                                                 &XXH3_freeState);
  XXH3_128bits_reset(state.get());
  std::vector<char> buffer(1 << 20);
  while (in) {
    in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
    const std::streamsize got = in.gcount();
    if (got > 0) XXH3_128bits_update(state.get(), buffer.data(), static_cast<size_t>(got));
  }
  if (in.bad()) throw Error(path.string() + ": read failed while checksumming");
  return Encode(XXH3_128bits_digest(state.get()));
}

std::string BytesChecksum(const std::string& bytes) {
  return Encode(XXH3_128bits(bytes.data(), bytes.size()));
}

std::string MemoryChecksum(const void* data, size_t size) {
  return Encode(XXH3_128bits(data, size));
}

}  // namespace vloc
