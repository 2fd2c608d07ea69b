#pragma once
// Image and depth-map files through OpenImageIO. In memory, images are cv::Mat:
//   colour CV_8UC3 in RGB order (not OpenCV's BGR), grey CV_8UC1, depth CV_32FC1 in metres
//   with 0 marking "no depth". Writers are atomic (see common/util/atomic_file.h).
//
// Depth files (docs/FORMATS.md, "Depth maps"):
//   *.depth  kapture's raw little-endian float32, row-major from the top-left pixel, metres;
//            the size is not in the file and comes from the depth sensor in sensors.txt;
//   *.depth.reg  the same bytes, as kapture's 7-Scenes importer names registered depth;
//   *.png    16-bit unsigned grey; metres = value * scale (e.g. scale 0.001: millimetres);
//            0 = no depth.

#include <filesystem>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

namespace vloc {

enum class ColorMode { kRgb, kGray };

struct ImageSize {
  int width = 0;
  int height = 0;
  int channels = 0;
};

// Reads an 8-bit image (JPEG, PNG, TIFF, ...), converting to the requested colour mode and
// 16-bit data down to 8 bits. Throws Error naming the file if it is missing or undecodable.
cv::Mat ReadImage(const std::filesystem::path& path, ColorMode mode = ColorMode::kRgb);
// The grey image ReadImage(path, ColorMode::kGray) gives of the RGB image ReadImage(path) gives
// (the same bytes): one decode for both. Throws Error for another type than CV_8UC3.
cv::Mat GrayFromRgb(const cv::Mat& rgb);
// Header only: no pixel decoding.
ImageSize ReadImageSize(const std::filesystem::path& path);
// Writes CV_8UC1/CV_8UC3 (RGB), CV_16UC1 or CV_16UC3 (RGB); the format follows the extension.
void WriteImage(const std::filesystem::path& path, const cv::Mat& image, int jpeg_quality = 95);

// Focal length in pixels from EXIF, if the file has enough of it: FocalLengthIn35mmFilm
// (f_px = f35 / 36 mm * max(width, height)), else FocalLength with FocalPlaneXResolution.
std::optional<double> ExifFocalLengthPx(const std::filesystem::path& path);

// Reads a depth map (see above). For *.depth, width/height are required and the file size
// must be width*height*4 bytes; for *.png the file's size is used and must match any
// non-zero width/height given. Throws FormatError on mismatch.
cv::Mat ReadDepthMap(const std::filesystem::path& path, int width = 0, int height = 0,
                     double png_scale = 0.001);
// Writes CV_32FC1 metres as *.depth or *.png (16-bit, value = round(depth / png_scale)).
// Non-finite and non-positive depths are written as "no depth". Throws Error if a depth
// does not fit 16 bits at the given scale.
void WriteDepthMap(const std::filesystem::path& path, const cv::Mat& depth_m,
                   double png_scale = 0.001);

// Surface-normal maps (docs/FORMATS.md, "Normal and label maps"): a 3-channel PNG, 8 or 16
// bits, channel c = (n_c + 1) / 2 * max in the camera frame (x right, y down, z forward,
// OpenCV's), all channels 0 = no normal. Read as CV_32FC3 unit vectors, (0, 0, 0) where none.
// Non-zero width/height must match. Throws FormatError naming the file otherwise.
cv::Mat ReadNormalMap(const std::filesystem::path& path, int width = 0, int height = 0);
// Writes CV_32FC3 normals (zero vectors = none) as a 16-bit PNG.
void WriteNormalMap(const std::filesystem::path& path, const cv::Mat& normals);
// The map of image record `record` (e.g. "query/q0001.jpg") in the folder `dir`:
// dir / <record without extension> + suffix (".normal.png", ".label.png").
std::filesystem::path RecordMapPath(const std::filesystem::path& dir, const std::string& record,
                                    const std::string& suffix);
// Label maps: a single-channel 8- or 16-bit PNG of class ids, 0 = unlabelled. Read as CV_16UC1.
cv::Mat ReadLabelMap(const std::filesystem::path& path, int width = 0, int height = 0);

}  // namespace vloc
