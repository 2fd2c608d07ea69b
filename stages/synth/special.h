#pragma once
// The two small matching benchmarks of thesis ch. 2, generated with exact ground truth:
//
//   panoramas (Sec. 2.2.3): pairs of equirectangular panoramas taken in the synthetic city a
//     few metres apart with arbitrary relative rotation. Written as a mapping-only kapture
//     (sensor model EQUIRECTANGULAR, w, h; poses in trajectories.txt) plus pairs.txt listing
//     the pairs (vloc.pairs; score = baseline in metres).
//   slants (Sec. 2.3.5, Graffiti-like): a textured plane seen frontally (img1) and from
//     increasingly slanted viewpoints (img2..imgN, 10 deg apart), with the exact homographies
//     H1toKp (Oxford affine-benchmark layout: a 3x3 matrix, rows on lines) mapping img1 pixels
//     to imgK pixels, in the OpenCV/hloc pixel convention (top-left pixel centre = (0, 0)).

#include <filesystem>
#include <string>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

namespace vloc::synth {

// Both return counts for the README and provenance.
// `num_pairs` = 0: the size's number of pairs (6, 20, 50); `width` = 0: the size's width
// (512, 1024, 2048 px; the height is half). The poses do not depend on the width.
nlohmann::json WritePanoramas(const std::filesystem::path& root, const std::string& size,
                              uint64_t seed, int num_pairs = 0, int width = 0);
nlohmann::json WriteSlants(const std::filesystem::path& root, const std::string& size,
                           uint64_t seed);

// Homography mapping pixels (OpenCV convention) of a pinhole view `a` to view `b` of the
// plane n^T X = d (world frame), for cameras K_a, K_b and poses cam_from_world.
Eigen::Matrix3d PlaneHomography(const Eigen::Matrix3d& K_a, const Eigen::Matrix3d& R_a,
                                const Eigen::Vector3d& t_a, const Eigen::Matrix3d& K_b,
                                const Eigen::Matrix3d& R_b, const Eigen::Vector3d& t_b,
                                const Eigen::Vector3d& n, double d);

}  // namespace vloc::synth
