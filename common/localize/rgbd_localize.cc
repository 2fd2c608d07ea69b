#include "common/localize/rgbd_localize.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "common/features/dense.h"
#include "common/io/text_artifacts.h"
#include "common/util/atomic_file.h"
#include "common/util/error.h"
#include "common/util/resources.h"

namespace vloc {

const NameTable<RgbdMatcher>& RgbdMatcherNames() {
  static const NameTable<RgbdMatcher> table = {{"sparse", RgbdMatcher::kSparse},
                                               {"dense", RgbdMatcher::kDense}};
  return table;
}

std::string RgbdMatcherName(RgbdMatcher matcher) { return NameOf(RgbdMatcherNames(), matcher); }

void RgbdLocalizeOptions::Check() const {
  CheckOption(candidates >= 1, "--pose-candidates must be >= 1");
  CheckOption(min_inliers >= 4, "--min-pnp-inliers must be >= 4");
  match.Check();
  dense.Check();
  lift.Check();
  pnp.Check();
  CheckOption(warp_rounds >= 0 && warp_rounds <= 5, "--dense-warp-rounds must be in 0..5");
  CheckOption(warp_radius_px >= 2 && warp_radius_px <= 16,
              "--dense-warp-radius-px must be in 2..16");
}

nlohmann::json PoseCandidate::ToJson() const {
  nlohmann::json j = {{"image", image},
                      {"rank", rank},
                      {"status", status},
                      {"matches", matches},
                      {"lifted", lifted},
                      {"inliers", inliers},
                      {"seconds", {{"matching", matching_seconds}, {"pnp", pnp_seconds}}}};
  if (warp_seconds > 0) j["seconds"]["warp"] = warp_seconds;
  if (coarse_matches > 0) j["coarse_matches"] = coarse_matches;
  if (warp_rounds > 0)
    j["warp"] = {{"rounds", warp_rounds},
                 {"inliers", warp_inliers},
                 {"correspondences", warp_correspondences}};
  if (!message.empty()) j["message"] = message;
  if (status == "ok" || status == "weak") {
    j["cam_from_world"] = PoseToJson(cam_from_world);
    j["mean_error_px"] = mean_error_px;
  }
  return j;
}

namespace {

constexpr double kWarpThresholdPx = 1.5;  // PnP inlier threshold of the warp rounds

// The database image seen from the query camera at `query_from_world`: each pixel with depth
// lifted to the world and splatted into the query image as a square of its projected size
// (nearest surface wins), carrying its grey value and world point. `holes` is 255 where no
// pixel landed.
struct WarpedView {
  cv::Mat gray;   // CV_8UC1
  cv::Mat world;  // CV_32FC3
  cv::Mat holes;  // CV_8UC1
};

WarpedView WarpIntoQuery(const RgbdImage& db, const cv::Mat& db_gray, const Camera& query_camera,
                         const Rigid3d& query_from_world, const LiftOptions& lift) {
  WarpedView w;
  const int width = query_camera.width, height = query_camera.height;
  w.gray = cv::Mat(height, width, CV_8UC1, cv::Scalar(0));
  w.world = cv::Mat(height, width, CV_32FC3, cv::Scalar(0, 0, 0));
  w.holes = cv::Mat(height, width, CV_8UC1, cv::Scalar(255));
  cv::Mat zbuf(height, width, CV_32FC1, cv::Scalar(std::numeric_limits<float>::infinity()));
  const Rigid3d world_from_db = db.cam_from_world.Inverse();
  const double focal_ratio = query_camera.MeanFocal() / db.camera.MeanFocal();
  for (int y = 0; y < db.depth.rows; ++y) {
    const float* depth = db.depth.ptr<float>(y);
    for (int x = 0; x < db.depth.cols; ++x) {
      const float d = depth[x];
      if (!std::isfinite(d) || d <= lift.min_depth_m ||
          (lift.max_depth_m > 0 && d > lift.max_depth_m))
        continue;
      const Eigen::Vector3d world =
          world_from_db * (db.camera.Unproject(Eigen::Vector2d(x + 0.5, y + 0.5)) * d);
      const Eigen::Vector3d in_query = query_from_world * world;
      if (in_query.z() <= 0) continue;
      const auto pixel = query_camera.Project(in_query);
      if (!pixel) continue;
      // The query pixels whose centres (COLMAP: u + 0.5) lie within half the projected pixel
      // size of the projection, a quarter pixel more so that neighbours leave no cracks.
      const double half = 0.5 * std::max(1.0, focal_ratio * d / in_query.z()) + 0.25;
      const int u0 = static_cast<int>(std::ceil(pixel->x() - 0.5 - half)),
                u1 = static_cast<int>(std::floor(pixel->x() - 0.5 + half)),
                v0 = static_cast<int>(std::ceil(pixel->y() - 0.5 - half)),
                v1 = static_cast<int>(std::floor(pixel->y() - 0.5 + half));
      const float z = static_cast<float>(in_query.z());
      for (int v = std::max(0, v0); v <= std::min(height - 1, v1); ++v) {
        for (int u = std::max(0, u0); u <= std::min(width - 1, u1); ++u) {
          float& best = zbuf.at<float>(v, u);
          if (z >= best) continue;
          best = z;
          w.gray.at<uchar>(v, u) = db_gray.at<uchar>(y, x);
          w.world.at<cv::Vec3f>(v, u) =
              cv::Vec3f(static_cast<float>(world.x()), static_cast<float>(world.y()),
                        static_cast<float>(world.z()));
          w.holes.at<uchar>(v, u) = 0;
        }
      }
    }
  }
  return w;
}

// One round of refinement by warping (vloc's): the database image is warped into the query at
// the candidate's pose, so that both are seen at the same scale and perspective; each query
// fine cell is searched within +-radius px in the warp for the position of its most similar
// dense RootSIFT (interior maxima only, regions without holes, a parabola to sub-pixel), and
// the world point rendered there is its 3D correspondence. Fills points2d (query, hloc pixels)
// and points3d.
void WarpCorrespondences(const LocalFeatures& query_fine, const WarpedView& warp, int fine_width,
                         int radius, double min_contrast, std::vector<Eigen::Vector2d>* points2d,
                         std::vector<Eigen::Vector3d>* points3d) {
  const DenseSiftField field(warp.gray, fine_width);
  cv::Mat holes_integral;
  cv::integral(warp.holes / 255, holes_integral, CV_32S);
  const int half = fine_width / 2;
  auto hole_free = [&](int x, int y) {
    const int x0 = x - half, y0 = y - half, x1 = x + half, y1 = y + half;
    if (x0 < 0 || y0 < 0 || x1 > warp.gray.cols || y1 > warp.gray.rows) return false;
    return holes_integral.at<int>(y1, x1) - holes_integral.at<int>(y0, x1) -
               holes_integral.at<int>(y1, x0) + holes_integral.at<int>(y0, x0) ==
           0;
  };
  const int side = 2 * radius + 1;
  std::vector<float> sim(static_cast<size_t>(side * side));
  float d[128];
  constexpr float kNone = -2;
  for (Eigen::Index q = 0; q < query_fine.size(); ++q) {
    const int xq = static_cast<int>(std::lround(query_fine.keypoints(q, 0))),
              yq = static_cast<int>(std::lround(query_fine.keypoints(q, 1)));
    const Eigen::VectorXf target = query_fine.descriptors.col(q);
    for (int dy = -radius; dy <= radius; ++dy) {
      for (int dx = -radius; dx <= radius; ++dx) {
        float& s = sim[static_cast<size_t>((dy + radius) * side + dx + radius)];
        s = kNone;
        if (hole_free(xq + dx, yq + dy) && field.Describe(xq + dx, yq + dy, min_contrast, d))
          s = Eigen::Map<const Eigen::VectorXf>(d, 128).dot(target);
      }
    }
    auto at = [&](int dx, int dy) {
      return sim[static_cast<size_t>((dy + radius) * side + dx + radius)];
    };
    int bx = 0, by = 0;
    for (int dy = -radius; dy <= radius; ++dy)
      for (int dx = -radius; dx <= radius; ++dx)
        if (at(dx, dy) > at(bx, by)) bx = dx, by = dy;
    if (at(bx, by) == kNone || std::abs(bx) == radius || std::abs(by) == radius) continue;
    auto vertex = [](float minus, float centre, float plus) {
      if (minus == kNone || plus == kNone) return 0.0;
      const double curvature = minus - 2.0 * centre + plus;
      return curvature < 0 ? std::clamp(0.5 * (minus - plus) / curvature, -0.5, 0.5) : 0.0;
    };
    const double ox = vertex(at(bx - 1, by), at(bx, by), at(bx + 1, by));
    const double oy = vertex(at(bx, by - 1), at(bx, by), at(bx, by + 1));
    const cv::Vec3f world = warp.world.at<cv::Vec3f>(yq + by, xq + bx);
    // The query cell at (xq, yq) sees the warp at (xq + bx + ox, ...): the world point of the
    // warp's pixel (xq + bx, yq + by) is seen at (xq - ox, yq - oy).
    points2d->emplace_back(xq - ox, yq - oy);
    points3d->emplace_back(world[0], world[1], world[2]);
  }
}

}  // namespace

PoseCandidate EstimateCandidatePose(const MatchView& query, const Camera& query_camera,
                                    const MatchView& database, const RgbdLoad& load,
                                    const std::string& image, int rank,
                                    const RgbdLocalizeOptions& options) {
  PoseCandidate c;
  c.image = image;
  c.rank = rank;
  if (!load.image) {
    c.status = load.status;
    c.message = load.message;
    return c;
  }
  const RgbdImage& rgbd = *load.image;
  WallTimer timer;
  // 2D-2D correspondences, as keypoint pairs.
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> pairs;
  if (options.matcher == RgbdMatcher::kSparse) {
    const QueryMatcher matcher(query.features.descriptors, options.match);
    const Matches m = matcher.Match(database.features.descriptors);
    for (size_t i = 0; i < m.matches0.size(); ++i) {
      if (m.matches0[i] < 0) continue;
      pairs.emplace_back(query.features.keypoints.row(static_cast<Eigen::Index>(i)).cast<double>(),
                         database.features.keypoints.row(m.matches0[i]).cast<double>());
    }
  } else {
    const DenseMatchResult m = CoarseToFineMatch(query.features, query.fine, database.features,
                                                 database.fine, options.dense);
    c.coarse_matches = m.coarse_matches;
    for (const auto& [q, d] : m.fine)
      pairs.emplace_back(query.fine.keypoints.row(q).cast<double>(),
                         database.fine.keypoints.row(d).cast<double>());
  }
  c.matches = static_cast<int>(pairs.size());
  // Lift the database side.
  std::vector<Eigen::Vector2d> points2d;
  std::vector<Eigen::Vector3d> points3d;
  for (const auto& [q, d] : pairs) {
    const auto world = LiftKeypoint(rgbd, d, options.lift);
    if (!world) continue;
    points2d.push_back(query_camera.CamFromImg(ColmapFromHlocPixel(q)));
    points3d.push_back(*world);
    c.query_points.push_back(q);
    c.database_points.push_back(d);
    c.world_points.push_back(*world);
  }
  c.lifted = static_cast<int>(points2d.size());
  c.matching_seconds = timer.Seconds();
  timer.Restart();
  const AbsolutePoseResult pose =
      EstimateAbsolutePose(points2d, points3d, query_camera.MeanFocal(), options.pnp);
  c.pnp_seconds = timer.Seconds();
  c.inliers = pose.num_inliers;
  c.inlier_mask = pose.inliers;
  if (pose.status != "ok") {
    c.status = pose.status;
    return c;
  }
  c.cam_from_world = pose.cam_from_world;
  c.mean_error_px = pose.mean_error_px;
  if (options.matcher == RgbdMatcher::kDense && !database.gray.empty() &&
      pose.num_inliers >= options.min_inliers) {
    const WallTimer warp_timer;
    for (int round = 0; round < options.warp_rounds; ++round) {
      const WarpedView warp =
          WarpIntoQuery(rgbd, database.gray, query_camera, c.cam_from_world, options.lift);
      std::vector<Eigen::Vector2d> warp2d;
      std::vector<Eigen::Vector3d> warp3d;
      // Later rounds start from a pose within a pixel or two: half the search radius.
      const int radius =
          round == 0 ? options.warp_radius_px : std::max(2, options.warp_radius_px / 2);
      WarpCorrespondences(query.network_fine ? query.warp_cells : query.fine, warp,
                          options.dense.fine_width_px, radius, options.dense.min_contrast, &warp2d,
                          &warp3d);
      std::vector<Eigen::Vector2d> normalized;
      for (const Eigen::Vector2d& p : warp2d)
        normalized.push_back(query_camera.CamFromImg(ColmapFromHlocPixel(p)));
      // Every correspondence lies within the search radius of the current pose's projection, so
      // the first pass's threshold would count them all: wrong ones (flat texture, where the
      // most similar pixel is anywhere in the window) are told apart at a pixel and a half.
      AbsolutePoseOptions pnp = options.pnp;
      pnp.max_error_px = std::min(pnp.max_error_px, kWarpThresholdPx);
      const AbsolutePoseResult refined =
          EstimateAbsolutePose(normalized, warp3d, query_camera.MeanFocal(), pnp);
      if (refined.status != "ok" || refined.num_inliers < options.min_inliers) break;
      c.cam_from_world = refined.cam_from_world;
      c.mean_error_px = refined.mean_error_px;
      c.warp_inliers = refined.num_inliers;
      c.warp_rounds = round + 1;
      c.warp_correspondences = static_cast<int>(warp3d.size());
    }
    c.warp_seconds = warp_timer.Seconds();
  }
  c.status = pose.num_inliers >= options.min_inliers ? "ok" : "weak";
  if (c.status == "weak")
    c.message = std::to_string(pose.num_inliers) + " PnP inliers (< --min-pnp-inliers)";
  return c;
}

int BestCandidate(const std::vector<PoseCandidate>& candidates) {
  int best = -1;
  for (size_t i = 0; i < candidates.size(); ++i) {
    if (!candidates[i].usable()) continue;
    if (best < 0 || candidates[i].inliers > candidates[best].inliers ||
        (candidates[i].inliers == candidates[best].inliers &&
         candidates[i].rank < candidates[best].rank))
      best = static_cast<int>(i);
  }
  return best;
}

namespace {

std::string FlatName(const std::string& query, const std::string& extension) {
  std::string name = query;
  for (char& c : name)
    if (c == '/' || c == '\\') c = '_';
  return name.substr(0, name.find_last_of('.')) + extension;
}

}  // namespace

std::string MatchPictureName(const std::string& query) { return FlatName(query, ".jpg"); }

std::string CorrespondencesName(const std::string& query) { return FlatName(query, ".txt"); }

void WriteCorrespondences(const std::filesystem::path& path, const std::string& query,
                          const std::vector<PoseCandidate>& candidates) {
  WriteTextFileAtomic(path, [&](std::ostream& out) {
    out << "# vloc format: vloc.correspondences 1\n"
        << "# query: " << query << "\n"
        << "# database_image, query_x, query_y, database_x, database_y, world_x, world_y, "
           "world_z, inlier\n";
    char line[256];
    for (const PoseCandidate& c : candidates) {
      for (size_t i = 0; i < c.world_points.size(); ++i) {
        const bool inlier = i < c.inlier_mask.size() && c.inlier_mask[i];
        std::snprintf(line, sizeof(line), ", %.3f, %.3f, %.3f, %.3f, %.6f, %.6f, %.6f, %d\n",
                      c.query_points[i].x(), c.query_points[i].y(), c.database_points[i].x(),
                      c.database_points[i].y(), c.world_points[i].x(), c.world_points[i].y(),
                      c.world_points[i].z(), inlier ? 1 : 0);
        out << c.image << line;
      }
    }
  });
}

cv::Mat MatchPicture(const cv::Mat& query_rgb, const cv::Mat& database_rgb,
                     const PoseCandidate& candidate) {
  const double s = static_cast<double>(query_rgb.rows) / database_rgb.rows;
  cv::Mat db;
  cv::resize(database_rgb, db, cv::Size(), s, s, cv::INTER_AREA);
  const int caption = 22;
  cv::Mat canvas(query_rgb.rows + caption, query_rgb.cols + db.cols, CV_8UC3,
                 cv::Scalar(255, 255, 255));
  query_rgb.copyTo(canvas(cv::Rect(0, 0, query_rgb.cols, query_rgb.rows)));
  db.copyTo(canvas(cv::Rect(query_rgb.cols, 0, db.cols, db.rows)));
  auto at = [](const Eigen::Vector2d& p, double scale, int dx) {
    return cv::Point2d(p.x() * scale + dx, p.y() * scale);
  };
  std::vector<size_t> inliers, outliers;
  for (size_t i = 0; i < candidate.query_points.size(); ++i)
    (i < candidate.inlier_mask.size() && candidate.inlier_mask[i] ? inliers : outliers)
        .push_back(i);
  for (size_t k = 0; k < outliers.size(); k += std::max<size_t>(1, outliers.size() / 400)) {
    const size_t i = outliers[k];
    cv::circle(canvas, at(candidate.query_points[i], 1, 0), 1, cv::Scalar(220, 40, 40), -1,
               cv::LINE_AA);
  }
  const size_t step = std::max<size_t>(1, inliers.size() / 400);
  for (size_t k = 0; k < inliers.size(); k += step) {
    const size_t i = inliers[k];
    cv::line(canvas, at(candidate.query_points[i], 1, 0),
             at(candidate.database_points[i], s, query_rgb.cols), cv::Scalar(40, 200, 40), 1,
             cv::LINE_AA);
  }
  const std::string text = candidate.image + "  " + std::to_string(candidate.matches) +
                           " matches, " + std::to_string(candidate.lifted) + " with depth, " +
                           std::to_string(candidate.inliers) + " PnP inliers (green)";
  cv::putText(canvas, text, cv::Point(4, canvas.rows - 6), cv::FONT_HERSHEY_SIMPLEX, 0.42,
              cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  return canvas;
}

}  // namespace vloc
