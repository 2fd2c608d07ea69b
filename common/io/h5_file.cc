#include "common/io/h5_file.h"

#include <hdf5.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <limits>
#include <mutex>

#include "common/util/error.h"

namespace vloc {
namespace {

std::recursive_mutex& H5Mutex() {
  static std::recursive_mutex mutex;
  return mutex;
}

void SilenceHdf5() {
  static std::once_flag once;
  std::call_once(once, [] {
    // Every file is closed by its H5File. A file whose close failed (a full disk) stays open
    // inside the library, and the library's exit handler would crash closing it again.
    H5dont_atexit();
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  });
}

// Closes an HDF5 handle with the matching function on scope exit.
class Handle {
 public:
  Handle(hid_t id, herr_t (*close)(hid_t)) : id_(id), close_(close) {}
  ~Handle() {
    if (id_ >= 0) close_(id_);
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  hid_t get() const { return id_; }
  bool ok() const { return id_ >= 0; }

 private:
  hid_t id_;
  herr_t (*close_)(hid_t);
};

// ": <strerror>" when the last failing HDF5 call left errno set (a full disk: ENOSPC).
std::string SystemReason() {
  return errno != 0 ? std::string(": ") + std::strerror(errno) : std::string();
}

void Write(hid_t file, const std::string& file_path, const std::string& object_path,
           const std::vector<uint64_t>& dims, hid_t mem_type, hid_t file_type, const void* data) {
  std::vector<hsize_t> h5_dims(dims.begin(), dims.end());
  errno = 0;
  Handle space(H5Screate_simple(static_cast<int>(h5_dims.size()), h5_dims.data(), nullptr),
               H5Sclose);
  Handle link_props(H5Pcreate(H5P_LINK_CREATE), H5Pclose);
  H5Pset_create_intermediate_group(link_props.get(), 1);
  if (H5Lexists(file, object_path.c_str(), H5P_DEFAULT) > 0) {
    H5Ldelete(file, object_path.c_str(), H5P_DEFAULT);
  }
  // No object timestamps: identical runs give identical bytes (checksums in provenance).
  Handle create_props(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
  H5Pset_obj_track_times(create_props.get(), 0);
  Handle dataset(H5Dcreate2(file, object_path.c_str(), file_type, space.get(), link_props.get(),
                            create_props.get(), H5P_DEFAULT),
                 H5Dclose);
  if (!space.ok() || !dataset.ok()) {
    throw Error(file_path + ": cannot create dataset '" + object_path + "'" + SystemReason());
  }
  uint64_t count = 1;
  for (uint64_t d : dims) count *= d;
  if (count > 0 && H5Dwrite(dataset.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0) {
    throw Error(file_path + ": cannot write dataset '" + object_path + "'" + SystemReason());
  }
}

template <typename T>
std::vector<T> Read(hid_t file, const std::string& file_path, const std::string& object_path,
                    hid_t mem_type, std::vector<uint64_t>* dims) {
  if (H5Lexists(file, object_path.c_str(), H5P_DEFAULT) <= 0) {
    throw FormatError(file_path, "no dataset '" + object_path + "'");
  }
  Handle dataset(H5Dopen2(file, object_path.c_str(), H5P_DEFAULT), H5Dclose);
  if (!dataset.ok()) throw FormatError(file_path, "cannot open dataset '" + object_path + "'");
  Handle space(H5Dget_space(dataset.get()), H5Sclose);
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank < 0) throw FormatError(file_path, "corrupt dataspace of '" + object_path + "'");
  std::vector<hsize_t> h5_dims(rank);
  H5Sget_simple_extent_dims(space.get(), h5_dims.data(), nullptr);
  // A corrupt header can claim any size: refuse one the file cannot hold (vloc and hloc store
  // uncompressed; a compressed dataset stays far below 1000x the file size) before allocating.
  uint64_t count = 1;
  std::error_code ec;
  const uint64_t limit = (std::filesystem::file_size(file_path, ec) + (1u << 20)) * 1000;
  for (hsize_t d : h5_dims) {
    if (d != 0 && count > limit / d) {
      throw FormatError(file_path, "dataset '" + object_path +
                                       "' claims more values than the file can hold (corrupt)");
    }
    count *= d;
  }
  if (count > limit / sizeof(T)) {
    throw FormatError(file_path, "dataset '" + object_path +
                                     "' claims more values than the file can hold (corrupt)");
  }
  std::vector<T> data(count);
  if (count > 0 &&
      H5Dread(dataset.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()) < 0) {
    throw FormatError(file_path,
                      "cannot read dataset '" + object_path + "' (truncated or corrupt file?)");
  }
  if (dims != nullptr) dims->assign(h5_dims.begin(), h5_dims.end());
  return data;
}

struct VisitState {
  std::string dataset_name;
  std::vector<std::string> groups;
  // A corrupt file can make H5Lvisit walk without end (objects it takes for new ones at every
  // level); an honest file holds at most one link per few bytes and no path deeper than a
  // few levels. Beyond these bounds the walk stops and the file is reported corrupt.
  uint64_t max_links = 0;
  uint64_t links = 0;
  bool too_many = false;
};

constexpr size_t kMaxLinkPathChars = 4096;

herr_t VisitLink(hid_t, const char* name, const H5L_info_t*, void* data) {
  auto* state = static_cast<VisitState*>(data);
  if (++state->links > state->max_links || std::strlen(name) > kMaxLinkPathChars) {
    state->too_many = true;
    return -1;  // stops the walk
  }
  const std::string path(name);
  const size_t slash = path.rfind('/');
  const std::string leaf = slash == std::string::npos ? path : path.substr(slash + 1);
  if (leaf == state->dataset_name && slash != std::string::npos) {
    state->groups.push_back(path.substr(0, slash));
  }
  return 0;
}

}  // namespace

H5File::H5File(const std::filesystem::path& path, Mode mode) : path_(path.string()) {
  std::lock_guard<std::recursive_mutex> lock(H5Mutex());
  SilenceHdf5();
  if (mode == Mode::kCreate) {
    errno = 0;
    file_ = H5Fcreate(path_.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
    if (file_ < 0) throw Error(path_ + ": cannot create HDF5 file" + SystemReason());
    return;
  }
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw Error(path_ + ": no such file");
  if (H5Fis_hdf5(path_.c_str()) <= 0) {
    throw FormatError(path_,
                      "not a readable HDF5 file (truncated or corrupt?); delete it and rerun "
                      "the stage that writes it");
  }
  file_ = H5Fopen(path_.c_str(), mode == Mode::kRead ? H5F_ACC_RDONLY : H5F_ACC_RDWR, H5P_DEFAULT);
  if (file_ < 0) {
    throw FormatError(path_, "cannot open HDF5 file (truncated, corrupt or locked?)");
  }
}

H5File::~H5File() {
  if (file_ < 0) return;
  std::lock_guard<std::recursive_mutex> lock(H5Mutex());
  H5Fclose(file_);
}

H5File::H5File(H5File&& other) noexcept : path_(std::move(other.path_)), file_(other.file_) {
  other.file_ = -1;
}

bool H5File::Exists(const std::string& object_path) const {
  std::lock_guard<std::recursive_mutex> lock(H5Mutex());
  // H5Lexists needs every intermediate link to exist: test each prefix.
  size_t pos = 0;
  while (true) {
    const size_t slash = object_path.find('/', pos);
    const std::string prefix = object_path.substr(0, slash);
    if (H5Lexists(file_, prefix.c_str(), H5P_DEFAULT) <= 0) return false;
    if (slash == std::string::npos) return true;
    pos = slash + 1;
  }
}

void H5File::Delete(const std::string& object_path) {
  std::lock_guard<std::recursive_mutex> lock(H5Mutex());
  if (Exists(object_path) && H5Ldelete(file_, object_path.c_str(), H5P_DEFAULT) < 0) {
    throw Error(path_ + ": cannot delete '" + object_path + "'");
  }
}

void H5File::Flush() {
  std::lock_guard<std::recursive_mutex> lock(H5Mutex());
  errno = 0;
  if (H5Fflush(file_, H5F_SCOPE_GLOBAL) < 0) throw Error(path_ + ": flush failed" + SystemReason());
}

void H5File::WriteFloat(const std::string& object_path, const std::vector<uint64_t>& dims,
                        const float* data) {
  std::lock_guard<std::recursive_mutex> lock(H5Mutex());
  Write(file_, path_, object_path, dims, H5T_NATIVE_FLOAT, H5T_IEEE_F32LE, data);
}

void H5File::WriteInt32(const std::string& object_path, const std::vector<uint64_t>& dims,
                        const int32_t* data) {
  std::lock_guard<std::recursive_mutex> lock(H5Mutex());
  Write(file_, path_, object_path, dims, H5T_NATIVE_INT32, H5T_STD_I32LE, data);
}

void H5File::WriteUInt64(const std::string& object_path, const std::vector<uint64_t>& dims,
                         const uint64_t* data) {
  std::lock_guard<std::recursive_mutex> lock(H5Mutex());
  Write(file_, path_, object_path, dims, H5T_NATIVE_UINT64, H5T_STD_U64LE, data);
}

std::vector<uint64_t> H5File::ReadUInt64(const std::string& object_path,
                                         std::vector<uint64_t>* dims) const {
  std::lock_guard<std::recursive_mutex> lock(H5Mutex());
  return Read<uint64_t>(file_, path_, object_path, H5T_NATIVE_UINT64, dims);
}

void H5File::WriteDouble(const std::string& object_path, const std::vector<uint64_t>& dims,
                         const double* data) {
  std::lock_guard<std::recursive_mutex> lock(H5Mutex());
  Write(file_, path_, object_path, dims, H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE, data);
}

std::vector<double> H5File::ReadDouble(const std::string& object_path,
                                       std::vector<uint64_t>* dims) const {
  std::lock_guard<std::recursive_mutex> lock(H5Mutex());
  return Read<double>(file_, path_, object_path, H5T_NATIVE_DOUBLE, dims);
}

void H5File::WriteText(const std::string& object_path, const std::string& text) {
  std::lock_guard<std::recursive_mutex> lock(H5Mutex());
  Write(file_, path_, object_path, {static_cast<uint64_t>(text.size())}, H5T_NATIVE_UINT8,
        H5T_STD_U8LE, text.data());
}

std::string H5File::ReadText(const std::string& object_path) const {
  std::lock_guard<std::recursive_mutex> lock(H5Mutex());
  std::vector<uint64_t> dims;
  const std::vector<uint8_t> bytes =
      Read<uint8_t>(file_, path_, object_path, H5T_NATIVE_UINT8, &dims);
  if (dims.size() != 1) throw FormatError(path_, "'" + object_path + "' is not 1-D text");
  return std::string(bytes.begin(), bytes.end());
}

std::vector<float> H5File::ReadFloat(const std::string& object_path,
                                     std::vector<uint64_t>* dims) const {
  std::lock_guard<std::recursive_mutex> lock(H5Mutex());
  return Read<float>(file_, path_, object_path, H5T_NATIVE_FLOAT, dims);
}

std::vector<int32_t> H5File::ReadInt32(const std::string& object_path,
                                       std::vector<uint64_t>* dims) const {
  std::lock_guard<std::recursive_mutex> lock(H5Mutex());
  return Read<int32_t>(file_, path_, object_path, H5T_NATIVE_INT32, dims);
}

void H5File::SetRootAttribute(const std::string& name, const std::string& value) {
  std::lock_guard<std::recursive_mutex> lock(H5Mutex());
  if (H5Aexists(file_, name.c_str()) > 0) H5Adelete(file_, name.c_str());
  Handle type(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(type.get(), std::max<size_t>(1, value.size()));
  H5Tset_strpad(type.get(), H5T_STR_NULLPAD);
  Handle space(H5Screate(H5S_SCALAR), H5Sclose);
  Handle attribute(
      H5Acreate2(file_, name.c_str(), type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  if (!attribute.ok() || H5Awrite(attribute.get(), type.get(), value.c_str()) < 0) {
    throw Error(path_ + ": cannot write attribute '" + name + "'");
  }
}

void H5File::SetRootAttribute(const std::string& name, int64_t value) {
  std::lock_guard<std::recursive_mutex> lock(H5Mutex());
  if (H5Aexists(file_, name.c_str()) > 0) H5Adelete(file_, name.c_str());
  Handle space(H5Screate(H5S_SCALAR), H5Sclose);
  Handle attribute(
      H5Acreate2(file_, name.c_str(), H5T_STD_I64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT),
      H5Aclose);
  if (!attribute.ok() || H5Awrite(attribute.get(), H5T_NATIVE_INT64, &value) < 0) {
    throw Error(path_ + ": cannot write attribute '" + name + "'");
  }
}

bool H5File::HasRootAttribute(const std::string& name) const {
  std::lock_guard<std::recursive_mutex> lock(H5Mutex());
  return H5Aexists(file_, name.c_str()) > 0;
}

std::string H5File::GetRootStringAttribute(const std::string& name) const {
  std::lock_guard<std::recursive_mutex> lock(H5Mutex());
  Handle attribute(H5Aopen(file_, name.c_str(), H5P_DEFAULT), H5Aclose);
  if (!attribute.ok()) throw FormatError(path_, "no attribute '" + name + "'");
  Handle type(H5Aget_type(attribute.get()), H5Tclose);
  if (H5Tget_class(type.get()) != H5T_STRING) {
    throw FormatError(path_, "attribute '" + name + "' is not a string");
  }
  if (H5Tis_variable_str(type.get()) > 0) {
    char* value = nullptr;
    Handle mem_type(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(mem_type.get(), H5T_VARIABLE);
    if (H5Aread(attribute.get(), mem_type.get(), &value) < 0 || value == nullptr) {
      throw FormatError(path_, "cannot read attribute '" + name + "'");
    }
    std::string out(value);
    H5free_memory(value);
    return out;
  }
  std::string value(H5Tget_size(type.get()), '\0');
  if (H5Aread(attribute.get(), type.get(), value.data()) < 0) {
    throw FormatError(path_, "cannot read attribute '" + name + "'");
  }
  value.erase(std::find(value.begin(), value.end(), '\0'), value.end());
  return value;
}

int64_t H5File::GetRootIntAttribute(const std::string& name) const {
  std::lock_guard<std::recursive_mutex> lock(H5Mutex());
  Handle attribute(H5Aopen(file_, name.c_str(), H5P_DEFAULT), H5Aclose);
  int64_t value = 0;
  if (!attribute.ok() || H5Aread(attribute.get(), H5T_NATIVE_INT64, &value) < 0) {
    throw FormatError(path_, "cannot read integer attribute '" + name + "'");
  }
  return value;
}

std::vector<std::string> H5File::GroupsWithDataset(const std::string& dataset_name) const {
  std::lock_guard<std::recursive_mutex> lock(H5Mutex());
  VisitState state{dataset_name, {}};
  hsize_t file_bytes = 0;  // the file's logical size, written or not yet flushed
  state.max_links = H5Fget_filesize(file_, &file_bytes) >= 0
                        ? file_bytes / 4 + 1024
                        : std::numeric_limits<uint64_t>::max();  // size unknown: no bound
  if (H5Lvisit(file_, H5_INDEX_NAME, H5_ITER_NATIVE, VisitLink, &state) < 0) {
    if (state.too_many) {
      throw FormatError(path_, "more links, or deeper ones, than the file can hold (corrupt)");
    }
    throw FormatError(path_, "cannot list contents (truncated or corrupt file?)");
  }
  std::sort(state.groups.begin(), state.groups.end());
  return state.groups;
}

void H5File::CopyFrom(const H5File& source, const std::string& object_path) {
  std::lock_guard<std::recursive_mutex> lock(H5Mutex());
  if (Exists(object_path)) throw Error(path_ + ": '" + object_path + "' exists already");
  Handle link_props(H5Pcreate(H5P_LINK_CREATE), H5Pclose);
  H5Pset_create_intermediate_group(link_props.get(), 1);
  errno = 0;
  if (H5Ocopy(source.file_, object_path.c_str(), file_, object_path.c_str(), H5P_DEFAULT,
              link_props.get()) < 0) {
    throw Error("cannot copy '" + object_path + "' from " + source.path_ + " to " + path_ +
                SystemReason());
  }
}

void H5File::StampFormat(const FormatId& format) {
  SetRootAttribute("vloc_format", std::string("vloc.") + format.name);
  SetRootAttribute("vloc_format_version", static_cast<int64_t>(format.version));
}

bool H5File::CheckFormatStamp(const FormatId& format) const {
  if (!HasRootAttribute("vloc_format")) return false;
  const std::string name = GetRootStringAttribute("vloc_format");
  const int64_t version =
      HasRootAttribute("vloc_format_version") ? GetRootIntAttribute("vloc_format_version") : 0;
  CheckFormat(path_, name, static_cast<long>(version), format);
  return true;
}

}  // namespace vloc
