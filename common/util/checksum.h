#pragma once
// File checksums for provenance sidecars: XXH3-128 (libxxhash), streamed, printed as
// "xxh3-128:<32 hex digits>". Fast enough (several GB/s) to hash every input of a stage.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

namespace vloc {

// Checksum of a file's bytes; throws Error if it cannot be read.
std::string FileChecksum(const std::filesystem::path& path);
// Checksum of a byte string (same encoding as FileChecksum).
std::string BytesChecksum(const std::string& bytes);
// Checksum of `size` bytes in memory (same encoding).
std::string MemoryChecksum(const void* data, size_t size);
// Checksum of a file's bytes from `offset` to its end (same encoding); throws Error.
std::string FileChecksumFrom(const std::filesystem::path& path, uint64_t offset);

}  // namespace vloc
