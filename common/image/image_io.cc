#include "common/image/image_io.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <fstream>
#include <mutex>
#include <vector>

#include <OpenImageIO/imageio.h>

#include "common/util/atomic_file.h"
#include "common/util/error.h"
#include "common/util/logging.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

// OpenImageIO 2.4 (Debian 12 ships 2.4.7.1) is not safe when two threads open JPEG files at
// once: JpgInput::open decodes the embedded ICC profile through decode_icc_profile, which
// races (upstream issue #3756; phone photos carry sRGB profiles, so real data crashes
// vloc-extract with SIGSEGV/SIGABRT). Opening a file reads only its header, so every open and
// create goes through this one lock, and the pixel decoding (read_image, the expensive part)
// stays parallel: each thread decodes with its own ImageInput, which OIIO supports.
// docs/THREADS.md lists the third-party calls vloc makes from worker threads.
std::mutex& OiioOpenMutex() {
  static std::mutex mutex;
  return mutex;
}

std::unique_ptr<OIIO::ImageInput> OpenInput(const fs::path& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw Error(path.string() + ": no such image file");
  std::unique_ptr<OIIO::ImageInput> input;
  {
    std::lock_guard<std::mutex> lock(OiioOpenMutex());
    input = OIIO::ImageInput::open(path.string());
  }
  if (!input) {
    throw FormatError(path.string(), "cannot decode image (" + OIIO::geterror() + ")");
  }
  return input;
}

std::string Extension(const fs::path& path) {
  std::string ext = path.extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

void WriteWithOiio(const fs::path& path, const cv::Mat& image, OIIO::TypeDesc type,
                   int jpeg_quality) {
  AtomicFile file(path);
  // The plugin is chosen from the final name; the bytes go to the temporary.
  std::unique_ptr<OIIO::ImageOutput> output;
  OIIO::ImageSpec spec(image.cols, image.rows, image.channels(), type);
  spec.attribute("CompressionQuality", jpeg_quality);
  {
    std::lock_guard<std::mutex> lock(OiioOpenMutex());
    output = OIIO::ImageOutput::create(path.string());
    if (!output) throw Error(path.string() + ": no image writer for this extension");
    if (!output->open(file.temp_path().string(), spec)) {
      throw Error(path.string() + ": cannot write (" + output->geterror() + ")");
    }
  }
  const cv::Mat contiguous = image.isContinuous() ? image : image.clone();
  const bool ok = output->write_image(type, contiguous.data);
  const bool closed = output->close();
  if (!ok || !closed) throw Error(path.string() + ": write failed (" + output->geterror() + ")");
  file.Commit();
}

// ".depth" for kapture's raw float32 maps, also under the ".depth.reg" name that kapture's
// 7-Scenes importer writes (depth registered to the colour camera); else the extension.
std::string DepthExtension(const fs::path& path) {
  const std::string name = path.filename().string();
  const std::string reg = ".depth.reg";
  if (name.size() > reg.size() && name.compare(name.size() - reg.size(), reg.size(), reg) == 0)
    return ".depth";
  return Extension(path);
}

// read_image succeeds on a truncated JPEG or PNG (the missing rows come out grey) and leaves
// the reason in the reader's error state: a file that ended early is refused; other decoder
// messages (extraneous bytes before a marker, ...) are warnings, as other tools treat them.
void CheckDecoded(const fs::path& path, OIIO::ImageInput& input) {
  if (!input.has_error()) return;
  const std::string message = input.geterror();
  for (const char* fatal : {"Premature end", "premature end", "truncated", "Truncated",
                            "Not enough image data", "ran out of data"}) {
    if (message.find(fatal) != std::string::npos) {
      throw FormatError(path.string(), "truncated image (" + message + ")");
    }
  }
  VLOC_LOG(Warning) << path.string() << ": " << message;
}

// lround(0.299 R + 0.587 G + 0.114 B) in double of the first three of `channels` interleaved
// 8-bit channels, through per-channel tables of the same products (the same sums, so the same
// bytes as computing them per pixel).
cv::Mat GrayFromColour(const cv::Mat& raw, int channels) {
  static const auto tables = [] {
    std::array<std::array<double, 256>, 3> t{};
    for (int v = 0; v < 256; ++v) t[0][v] = 0.299 * v, t[1][v] = 0.587 * v, t[2][v] = 0.114 * v;
    return t;
  }();
  cv::Mat out(raw.rows, raw.cols, CV_8UC1);
  for (int y = 0; y < raw.rows; ++y) {
    const uint8_t* src = raw.ptr<uint8_t>(y);
    uint8_t* dst = out.ptr<uint8_t>(y);
    for (int x = 0; x < raw.cols; ++x, src += channels) {
      dst[x] = static_cast<uint8_t>(
          std::lround(tables[0][src[0]] + tables[1][src[1]] + tables[2][src[2]]));
    }
  }
  return out;
}

}  // namespace

cv::Mat ReadImage(const fs::path& path, ColorMode mode) {
  auto input = OpenInput(path);
  const OIIO::ImageSpec& spec = input->spec();
  const int channels = spec.nchannels;
  // RGB files read straight into the result; others through a buffer of the file's channels.
  const bool direct = mode == ColorMode::kRgb && channels == 3;
  cv::Mat raw(spec.height, spec.width, CV_8UC(channels));
  if (!input->read_image(0, 0, 0, channels, OIIO::TypeDesc::UINT8, raw.data)) {
    throw FormatError(path.string(), "truncated or corrupt image (" + input->geterror() + ")");
  }
  CheckDecoded(path, *input);
  input->close();
  if (direct) return raw;
  const int colour_channels = channels >= 3 ? 3 : 1;  // drop alpha
  cv::Mat out;
  if (mode == ColorMode::kGray) {
    if (colour_channels == 1) {
      out.create(raw.rows, raw.cols, CV_8UC1);
      for (int y = 0; y < raw.rows; ++y) {
        const uint8_t* src = raw.ptr<uint8_t>(y);
        uint8_t* dst = out.ptr<uint8_t>(y);
        for (int x = 0; x < raw.cols; ++x, src += channels) dst[x] = src[0];
      }
      return out;
    }
    return GrayFromColour(raw, channels);
  } else {
    out.create(raw.rows, raw.cols, CV_8UC3);
    for (int y = 0; y < raw.rows; ++y) {
      const uint8_t* src = raw.ptr<uint8_t>(y);
      uint8_t* dst = out.ptr<uint8_t>(y);
      for (int x = 0; x < raw.cols; ++x, src += channels, dst += 3) {
        for (int c = 0; c < 3; ++c) dst[c] = src[colour_channels == 1 ? 0 : c];
      }
    }
  }
  return out;
}

cv::Mat GrayFromRgb(const cv::Mat& rgb) {
  if (rgb.type() != CV_8UC3) throw Error("GrayFromRgb needs an 8-bit RGB image");
  return GrayFromColour(rgb, 3);
}

ImageSize ReadImageSize(const fs::path& path) {
  auto input = OpenInput(path);
  const OIIO::ImageSpec& spec = input->spec();
  return {spec.width, spec.height, spec.nchannels};
}

void WriteImage(const fs::path& path, const cv::Mat& image, int jpeg_quality) {
  if (image.empty()) throw Error(path.string() + ": refusing to write an empty image");
  switch (image.type()) {
    case CV_8UC1:
    case CV_8UC3:
      WriteWithOiio(path, image, OIIO::TypeDesc::UINT8, jpeg_quality);
      return;
    case CV_16UC1:
    case CV_16UC3:
      WriteWithOiio(path, image, OIIO::TypeDesc::UINT16, jpeg_quality);
      return;
    default:
      throw Error(path.string() + ": unsupported image type (want 8- or 16-bit grey/RGB)");
  }
}

std::optional<double> ExifFocalLengthPx(const fs::path& path) {
  auto input = OpenInput(path);
  const OIIO::ImageSpec& spec = input->spec();
  const double max_side = std::max(spec.width, spec.height);
  const int f35 = spec.get_int_attribute("Exif:FocalLengthIn35mmFilm", 0);
  if (f35 > 0) return f35 / 36.0 * max_side;
  const float f_mm = spec.get_float_attribute("Exif:FocalLength", 0.0f);
  const float x_resolution = spec.get_float_attribute("Exif:FocalPlaneXResolution", 0.0f);
  const int unit = spec.get_int_attribute("Exif:FocalPlaneResolutionUnit", 2);
  const double unit_mm = unit == 3 ? 10.0 : unit == 4 ? 1.0 : unit == 5 ? 0.001 : 25.4;
  if (f_mm > 0 && x_resolution > 0) return f_mm * x_resolution / unit_mm;
  return std::nullopt;
}

cv::Mat ReadDepthMap(const fs::path& path, int width, int height, double png_scale) {
  const std::string ext = DepthExtension(path);
  if (ext == ".depth") {
    if (width <= 0 || height <= 0) {
      throw Error(path.string() + ": a .depth map needs its size from the depth sensor");
    }
    std::error_code ec;
    const auto size = fs::file_size(path, ec);
    if (ec) throw Error(path.string() + ": no such depth file");
    const auto expected = static_cast<uintmax_t>(width) * height * sizeof(float);
    if (size != expected) {
      throw FormatError(path.string(), "depth file has " + std::to_string(size) +
                                           " bytes, expected " + std::to_string(expected) + " (" +
                                           std::to_string(width) + "x" + std::to_string(height) +
                                           " float32)");
    }
    cv::Mat depth(height, width, CV_32FC1);
    std::ifstream in(path, std::ios::binary);
    in.read(reinterpret_cast<char*>(depth.data), static_cast<std::streamsize>(expected));
    if (!in) throw Error(path.string() + ": read failed");
    static_assert(sizeof(float) == 4, "float32 expected");
    for (int y = 0; y < height; ++y) {
      float* row = depth.ptr<float>(y);
      for (int x = 0; x < width; ++x) {
        if (!std::isfinite(row[x]) || row[x] < 0) row[x] = 0;
      }
    }
    return depth;
  }
  if (ext == ".png") {
    if (!(png_scale > 0)) throw Error("depth PNG scale must be positive");
    auto input = OpenInput(path);
    const OIIO::ImageSpec& spec = input->spec();
    if (spec.nchannels != 1 || spec.format != OIIO::TypeDesc::UINT16) {
      throw FormatError(path.string(), "depth PNG must be 16-bit single channel");
    }
    if ((width > 0 && spec.width != width) || (height > 0 && spec.height != height)) {
      throw FormatError(path.string(), "depth PNG is " + std::to_string(spec.width) + "x" +
                                           std::to_string(spec.height) + ", sensor says " +
                                           std::to_string(width) + "x" + std::to_string(height));
    }
    cv::Mat raw(spec.height, spec.width, CV_16UC1);
    if (!input->read_image(0, 0, 0, 1, OIIO::TypeDesc::UINT16, raw.data)) {
      throw FormatError(path.string(), "truncated or corrupt depth PNG");
    }
    CheckDecoded(path, *input);
    cv::Mat depth;
    raw.convertTo(depth, CV_32FC1, png_scale);
    return depth;
  }
  throw Error(path.string() + ": unknown depth map extension (use .depth, .depth.reg or .png)");
}

void WriteDepthMap(const fs::path& path, const cv::Mat& depth_m, double png_scale) {
  if (depth_m.type() != CV_32FC1 || depth_m.empty()) {
    throw Error(path.string() + ": depth map must be a non-empty CV_32FC1 image in metres");
  }
  const std::string ext = DepthExtension(path);
  if (ext == ".depth") {
    cv::Mat clean = depth_m.clone();
    for (int y = 0; y < clean.rows; ++y) {
      float* row = clean.ptr<float>(y);
      for (int x = 0; x < clean.cols; ++x) {
        if (!std::isfinite(row[x]) || row[x] <= 0) row[x] = 0;
      }
    }
    WriteTextFileAtomic(path, [&](std::ostream& out) {
      out.write(reinterpret_cast<const char*>(clean.data),
                static_cast<std::streamsize>(clean.total() * sizeof(float)));
    });
    return;
  }
  if (ext == ".png") {
    if (!(png_scale > 0)) throw Error("depth PNG scale must be positive");
    cv::Mat raw(depth_m.rows, depth_m.cols, CV_16UC1);
    for (int y = 0; y < depth_m.rows; ++y) {
      const float* src = depth_m.ptr<float>(y);
      uint16_t* dst = raw.ptr<uint16_t>(y);
      for (int x = 0; x < depth_m.cols; ++x) {
        const float d = src[x];
        if (!std::isfinite(d) || d <= 0) {
          dst[x] = 0;
          continue;
        }
        const double value = std::round(d / png_scale);
        if (value > 65535) {
          throw Error(path.string() + ": depth " + std::to_string(d) +
                      " m does not fit 16 bits at scale " + std::to_string(png_scale) +
                      " m/unit; use a coarser scale or a .depth file");
        }
        dst[x] = static_cast<uint16_t>(std::max(1.0, value));
      }
    }
    WriteImage(path, raw);
    return;
  }
  throw Error(path.string() + ": unknown depth map extension (use .depth, .depth.reg or .png)");
}

namespace {

// A whole PNG read as 16-bit unsigned with `channels` channels (8-bit files scaled to 16 bits
// by OIIO), checked against the expected size.
cv::Mat ReadPng16(const fs::path& path, int channels, int width, int height, const char* what) {
  auto input = OpenInput(path);
  const OIIO::ImageSpec& spec = input->spec();
  if (spec.nchannels != channels ||
      (spec.format != OIIO::TypeDesc::UINT16 && spec.format != OIIO::TypeDesc::UINT8)) {
    throw FormatError(path.string(), std::string(what) + " must be an 8- or 16-bit " +
                                         (channels == 1 ? "single-channel" : "3-channel") +
                                         " image, found " + std::to_string(spec.nchannels) +
                                         " channels of " + spec.format.c_str());
  }
  if ((width > 0 && spec.width != width) || (height > 0 && spec.height != height)) {
    throw FormatError(path.string(), std::string(what) + " is " + std::to_string(spec.width) + "x" +
                                         std::to_string(spec.height) + ", the image is " +
                                         std::to_string(width) + "x" + std::to_string(height));
  }
  const bool eight = spec.format == OIIO::TypeDesc::UINT8;
  cv::Mat raw(spec.height, spec.width, eight ? CV_8UC(channels) : CV_16UC(channels));
  if (!input->read_image(0, 0, 0, channels, eight ? OIIO::TypeDesc::UINT8 : OIIO::TypeDesc::UINT16,
                         raw.data)) {
    throw FormatError(path.string(), std::string("truncated or corrupt ") + what);
  }
  CheckDecoded(path, *input);
  if (!eight) return raw;
  cv::Mat wide;
  raw.convertTo(wide, CV_16UC(channels), channels == 1 ? 1.0 : 65535.0 / 255.0);
  return wide;
}

}  // namespace

cv::Mat ReadNormalMap(const fs::path& path, int width, int height) {
  const cv::Mat raw = ReadPng16(path, 3, width, height, "normal map");
  cv::Mat normals(raw.size(), CV_32FC3);
  for (int y = 0; y < raw.rows; ++y) {
    const cv::Vec3w* src = raw.ptr<cv::Vec3w>(y);
    cv::Vec3f* dst = normals.ptr<cv::Vec3f>(y);
    for (int x = 0; x < raw.cols; ++x) {
      if (src[x] == cv::Vec3w(0, 0, 0)) {
        dst[x] = cv::Vec3f(0, 0, 0);
        continue;
      }
      cv::Vec3f n;
      for (int c = 0; c < 3; ++c) n[c] = src[x][c] / 65535.0f * 2 - 1;
      const float norm = static_cast<float>(cv::norm(n));
      dst[x] = norm > 1e-3f ? n / norm : cv::Vec3f(0, 0, 0);
    }
  }
  return normals;
}

void WriteNormalMap(const fs::path& path, const cv::Mat& normals) {
  if (normals.type() != CV_32FC3 || normals.empty())
    throw Error(path.string() + ": a normal map must be a non-empty CV_32FC3 image");
  cv::Mat raw(normals.size(), CV_16UC3);
  for (int y = 0; y < normals.rows; ++y) {
    const cv::Vec3f* src = normals.ptr<cv::Vec3f>(y);
    cv::Vec3w* dst = raw.ptr<cv::Vec3w>(y);
    for (int x = 0; x < normals.cols; ++x) {
      const float norm = static_cast<float>(cv::norm(src[x]));
      if (!(norm > 1e-6f) || !std::isfinite(norm)) {
        dst[x] = cv::Vec3w(0, 0, 0);
        continue;
      }
      for (int c = 0; c < 3; ++c)
        dst[x][c] = static_cast<uint16_t>(
            std::clamp<long>(std::lround((src[x][c] / norm + 1) / 2 * 65535.0), 1, 65535));
    }
  }
  WriteImage(path, raw);
}

fs::path RecordMapPath(const fs::path& dir, const std::string& record, const std::string& suffix) {
  const fs::path p(record);
  return dir / p.parent_path() / (p.stem().string() + suffix);
}

cv::Mat ReadLabelMap(const fs::path& path, int width, int height) {
  return ReadPng16(path, 1, width, height, "label map");
}

}  // namespace vloc
