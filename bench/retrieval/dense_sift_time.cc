// Dense RootSIFT speed: vloc's dsift-style implementation (common/features/dense.h) against
// OpenCV's SIFT descriptor computed per keypoint on the same grid (4 region widths, 4 px
// stride), on one 640x480 image, one thread; plus the VLAD assignment to 128 words.
//
//   bench_dense_sift_time IMAGE
#include <chrono>
#include <cstdio>

#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "common/features/dense.h"
#include "common/image/image_io.h"
#include "common/retrieval/vlad.h"

using namespace vloc;

namespace {
double Ms(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: bench_dense_sift_time IMAGE\n");
    return 2;
  }
  cv::Mat image;
  cv::resize(ReadImage(argv[1], ColorMode::kGray), image, cv::Size(640, 480), 0, 0, cv::INTER_AREA);
  const DenseSiftOptions options;
  double ours = 1e30, theirs = 1e30, vlad = 1e30;
  Eigen::Index count = 0;
  size_t keypoints_count = 0;
  const RowMatrixXf codebook = RowMatrixXf::Random(128, 128);
  for (int repeat = 0; repeat < 3; ++repeat) {  // best of 3 (the first run pays page faults)
    auto t = std::chrono::steady_clock::now();
    const DescriptorMatrix d = DenseRootSift(image, options);
    ours = std::min(ours, Ms(t));
    count = d.cols();
    t = std::chrono::steady_clock::now();
    Vlad(d, codebook);
    vlad = std::min(vlad, Ms(t));
    std::vector<cv::KeyPoint> keypoints;
    for (int width : options.region_widths_px) {
      for (int y = width / 2; y + width / 2 <= image.rows; y += options.stride_px) {
        for (int x = width / 2; x + width / 2 <= image.cols; x += options.stride_px) {
          keypoints.emplace_back(cv::Point2f(static_cast<float>(x), static_cast<float>(y)),
                                 width / 6.0f, 0.0f);
        }
      }
    }
    keypoints_count = keypoints.size();
    t = std::chrono::steady_clock::now();
    cv::Mat descriptors;
    cv::SIFT::create()->compute(image, keypoints, descriptors);
    theirs = std::min(theirs, Ms(t));
  }
  std::printf("640x480, widths 16/24/32/40 px, stride 4 px, best of 3, one thread\n");
  std::printf(
      "vloc dense RootSIFT     %7.1f ms  (%lld descriptors kept after the contrast threshold)\n",
      ours, static_cast<long long>(count));
  std::printf("OpenCV SIFT::compute    %7.1f ms  (%zu grid keypoints)\n", theirs, keypoints_count);
  std::printf("VLAD assignment, K=128  %7.1f ms\n", vlad);
  return 0;
}
