#pragma once
// File checksums for provenance sidecars: XXH3-128 (libxxhash), streamed, printed as
// "xxh3-128:<32 hex digits>". Fast enough (several GB/s) to hash every input of a stage.

#include <filesystem>
#include <string>

namespace vloc {

// Checksum of a file's bytes; throws Error if it cannot be read.
std::string FileChecksum(const std::filesystem::path& path);
// Checksum of a byte string (same encoding as FileChecksum).
std::string BytesChecksum(const std::string& bytes);

}  // namespace vloc
