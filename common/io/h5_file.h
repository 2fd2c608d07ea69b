#pragma once
// A small RAII layer over the HDF5 C API for vloc's artifacts. Every call holds one
// process-wide lock (Debian's libhdf5 is not built thread-safe), checks HDF5's return codes
// and throws Error/FormatError naming the file and object; HDF5's own error stack printing is
// silenced. Object paths may contain '/' (image names with folders become nested groups, as
// h5py does); intermediate groups are created on write.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "common/io/format.h"

namespace vloc {

class H5File {
 public:
  enum class Mode { kRead, kReadWrite, kCreate /* truncates */ };
  H5File(const std::filesystem::path& path, Mode mode);
  ~H5File();
  H5File(H5File&& other) noexcept;
  H5File(const H5File&) = delete;
  H5File& operator=(const H5File&) = delete;
  H5File& operator=(H5File&&) = delete;

  const std::string& path() const { return path_; }
  bool Exists(const std::string& object_path) const;
  void Delete(const std::string& object_path);
  void Flush();

  // Datasets of float32, int32 or uint8 with any rank; `dims` in HDF5 (row-major) order.
  void WriteFloat(const std::string& object_path, const std::vector<uint64_t>& dims,
                  const float* data);
  void WriteInt32(const std::string& object_path, const std::vector<uint64_t>& dims,
                  const int32_t* data);
  void WriteUInt64(const std::string& object_path, const std::vector<uint64_t>& dims,
                   const uint64_t* data);
  void WriteDouble(const std::string& object_path, const std::vector<uint64_t>& dims,
                   const double* data);
  // Text as a 1-D uint8 dataset of its bytes (h5py: bytes(f[path][()]).decode()).
  void WriteText(const std::string& object_path, const std::string& text);
  // Reads with conversion from any stored numeric type (float16/64, integers, ...).
  std::vector<float> ReadFloat(const std::string& object_path, std::vector<uint64_t>* dims) const;
  std::vector<int32_t> ReadInt32(const std::string& object_path, std::vector<uint64_t>* dims) const;
  std::vector<uint64_t> ReadUInt64(const std::string& object_path,
                                   std::vector<uint64_t>* dims) const;
  std::vector<double> ReadDouble(const std::string& object_path, std::vector<uint64_t>* dims) const;
  std::string ReadText(const std::string& object_path) const;

  // Root attributes.
  void SetRootAttribute(const std::string& name, const std::string& value);
  void SetRootAttribute(const std::string& name, int64_t value);
  bool HasRootAttribute(const std::string& name) const;
  std::string GetRootStringAttribute(const std::string& name) const;
  int64_t GetRootIntAttribute(const std::string& name) const;

  // Paths (relative to the root, no leading '/') of every group holding a dataset called
  // `dataset_name`, sorted.
  std::vector<std::string> GroupsWithDataset(const std::string& dataset_name) const;

  // Copies the object (group or dataset, recursively) at `object_path` of `source` to the
  // same path here, creating intermediate groups. Throws Error if it exists here already.
  void CopyFrom(const H5File& source, const std::string& object_path);
  // Stamps vloc_format / vloc_format_version.
  void StampFormat(const FormatId& format);
  // Checks the stamp if present (rejects another format or a newer version); returns false
  // for an unstamped file (e.g. written by hloc), which is accepted.
  bool CheckFormatStamp(const FormatId& format) const;

 private:
  std::string path_;
  int64_t file_ = -1;  // hid_t
};

}  // namespace vloc
