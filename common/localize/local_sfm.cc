#include "common/localize/local_sfm.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <map>
#include <set>

#include "common/util/error.h"
#include "common/util/parallel.h"
#include "common/util/resources.h"
#include "common/util/text.h"
#include "common/util/workspace.h"

namespace vloc {

namespace fs = std::filesystem;

std::vector<std::string> ColmapMapperFlags(const LocalSfmOptions& options) {
  std::vector<std::string> flags = {"--Mapper.ba_refine_focal_length",
                                    "0",
                                    "--Mapper.ba_refine_principal_point",
                                    "0",
                                    "--Mapper.ba_refine_extra_params",
                                    "0",
                                    "--Mapper.num_threads",
                                    std::to_string(options.colmap_threads)};
  for (const auto& [key, value] : options.mapper_options) {
    flags.push_back("--Mapper." + key);
    flags.push_back(value);
  }
  return flags;
}

static TwoViewConfig TwoViewConfigOf(GeometryModel model) {
  switch (model) {
    case GeometryModel::kEssential:
      return TwoViewConfig::kCalibrated;
    case GeometryModel::kHomography:
      return TwoViewConfig::kPlanar;
    default:
      return TwoViewConfig::kUncalibrated;
  }
}

void ImportColmapWorkspace(const LocalProblem& problem, GeometryModel geometry, size_t first_posed,
                           const fs::path& workspace) {
  const std::vector<std::string>& images = problem.images;
  std::vector<int> ids(images.size());
  ColmapModel input;
  {
    ColmapDatabase db(workspace / "database.db");
    db.Begin();
    for (size_t i = 0; i < images.size(); ++i) {
      const fs::path link = workspace / "images" / images[i];
      fs::create_directories(link.parent_path());
      std::error_code ec;
      fs::create_symlink(fs::absolute(problem.files[i]), link, ec);
      const int camera_id = db.AddCamera(*problem.cameras[i]);
      ids[i] = db.AddImage(images[i], camera_id);
      db.AddKeypoints(ids[i], (*problem.features)[i]);
      if (i >= first_posed) {
        input.cameras[camera_id] = *problem.cameras[i];
        ColmapImage image;
        image.image_id = ids[i], image.camera_id = camera_id, image.name = images[i];
        image.cam_from_world = problem.poses.at(i).value();
        input.images[ids[i]] = image;
      }
    }
    const TwoViewConfig config = TwoViewConfigOf(geometry);
    for (const LocalPair& p : *problem.pairs)
      db.AddMatches(ids[p.a], ids[p.b], p.inliers.matches0, true, config);
    db.Commit();
  }
  if (first_posed < images.size()) WriteColmapModelText(workspace / "input", input);
}

namespace {

// database.db and, for sfm-init, the input model with the database images at their known poses.
void ImportLocalProblem(const LocalProblem& problem, const LocalSfmOptions& options,
                        const fs::path& workspace) {
  ImportColmapWorkspace(problem, options.geometry,
                        options.engine == LocalSfmEngine::kSfmInit ? 1 : problem.images.size(),
                        workspace);
}

}  // namespace

const NameTable<QueryRegistrar>& QueryRegistrarNames() {
  static const NameTable<QueryRegistrar> table = {
      {"colmap", QueryRegistrar::kColmap},
      {"p3p", QueryRegistrar::kP3p},
      {"colmap-then-p3p", QueryRegistrar::kColmapThenP3p}};
  return table;
}

void GuidedMatchOptions::Check() const {
  if (!(radius_px == 0 || (radius_px >= 1 && radius_px <= 200)))
    throw UsageError("--guided-matching-px must be 0 (off) or in [1, 200] px");
  if (min_inliers < 4) throw UsageError("--guided-min-inliers must be >= 4 (P3P's minimum)");
  if (!(ratio > 0 && ratio <= 1)) throw UsageError("--guided-ratio must be in (0, 1]");
  if (rounds < 1 || rounds > 10) throw UsageError("--guided-rounds must be in [1, 10]");
  if (!(max_angle_rad > 0 && max_angle_rad <= M_PI / 2))
    throw UsageError("--guided-max-angle must be in (0, pi/2] radians");
  if (!(direct_ratio >= 0 && direct_ratio <= 1))
    throw UsageError("--direct-matching-ratio must be 0 (off) or in (0, 1]");
}

namespace {

// What guided matching looks up, the same in every round: each point's track as (features,
// keypoint) from the model's database images (found by name), and the query's keypoints binned
// in cells of the radius, so that a window touches at most 3 x 3 cells.
class GuidedMatchIndex {
 public:
  // (A radius of 0, direct matching only, bins the keypoints in 16 px cells, unused.)
  GuidedMatchIndex(const LocalProblem& problem, const ColmapModel& model, double radius_px)
      : query_(problem.features->at(0)),
        camera_(*problem.cameras.at(0)),
        r_(radius_px > 0 ? radius_px : 16) {
    std::map<std::string, size_t> index;
    for (size_t i = 1; i < problem.images.size(); ++i) index[problem.images[i]] = i;
    for (const auto& [id, image] : model.images) {
      auto found = index.find(image.name);
      if (found == index.end()) continue;
      const LocalFeatures& features = problem.features->at(found->second);
      if (features.descriptors.rows() != query_.descriptors.rows()) continue;
      for (size_t k = 0; k < image.point3d_ids.size(); ++k) {
        const int64_t point = image.point3d_ids[k];
        if (point < 0 || static_cast<int>(k) >= features.size()) continue;
        if (auto p = model.points.find(point); p != model.points.end()) {
          Track& track = tracks_[point];
          track.xyz = &p->second.xyz;
          track.observations.push_back({&features, static_cast<int>(k)});
        }
      }
    }
    columns_ = std::max(1, static_cast<int>(std::ceil(camera_.width / r_)) + 1);
    rows_ = std::max(1, static_cast<int>(std::ceil(camera_.height / r_)) + 1);
    cells_.resize(static_cast<size_t>(columns_) * rows_);
    pixels_.resize(query_.size());
    for (int k = 0; k < query_.size(); ++k) {
      pixels_[k] = ColmapFromHlocPixel(query_.keypoints.row(k).cast<double>());
      const auto [cx, cy] = CellOf(pixels_[k]);
      cells_[static_cast<size_t>(cy) * columns_ + cx].push_back(k);
    }
  }

  std::vector<std::pair<int, int64_t>> Match(const Rigid3d& cam_from_world,
                                             const GuidedMatchOptions& options) const {
    const float ratio2 = static_cast<float>(options.ratio * options.ratio);
    const float max_distance2 = static_cast<float>(2 - 2 * std::cos(options.max_angle_rad));
    // Per query keypoint: the nearest point that chose it, by descriptor distance.
    std::map<int, std::pair<float, int64_t>> chosen;
    for (const auto& [point, track] : tracks_) {
      const std::optional<Eigen::Vector2d> projected = camera_.Project(cam_from_world * *track.xyz);
      if (!projected || !camera_.IsInside(*projected)) continue;
      const auto [cx, cy] = CellOf(*projected);
      // The two nearest keypoints (by descriptor) within the radius.
      float best = std::numeric_limits<float>::infinity(), second = best;
      int best_k = -1;
      for (int y = std::max(0, cy - 1); y <= std::min(rows_ - 1, cy + 1); ++y) {
        for (int x = std::max(0, cx - 1); x <= std::min(columns_ - 1, cx + 1); ++x) {
          for (const int k : cells_[static_cast<size_t>(y) * columns_ + x]) {
            if ((pixels_[k] - *projected).squaredNorm() > r_ * r_) continue;
            float distance = std::numeric_limits<float>::infinity();
            for (const Observation& o : track.observations)
              distance = std::min(distance, UnitDistance2(query_.descriptors.col(k),
                                                          o.features->descriptors.col(o.keypoint)));
            if (distance < best) {
              second = best;
              best = distance;
              best_k = k;
            } else if (distance < second) {
              second = distance;
            }
          }
        }
      }
      if (best_k < 0 || !(best <= max_distance2) || !(best < ratio2 * second || std::isinf(second)))
        continue;
      auto [it, inserted] = chosen.try_emplace(best_k, best, point);
      if (!inserted && best < it->second.first) it->second = {best, point};
    }
    std::vector<std::pair<int, int64_t>> out;
    for (const auto& [k, choice] : chosen) out.emplace_back(k, choice.second);
    return out;
  }

  // Direct 2D-3D matching: every query keypoint against every point (the nearest of its
  // track's descriptors), ratio test between the two nearest points; one keypoint per point.
  // Exhaustive: a local model holds hundreds to a few thousand observations, where the global
  // model's ModelMatcher (global_model.h) searches millions of mean track descriptors by FLANN.
  std::vector<std::pair<int, int64_t>> Direct(const GuidedMatchOptions& options) const {
    const int dims = static_cast<int>(query_.descriptors.rows());
    std::vector<int64_t> ids;
    std::vector<int> first;  // per point, its first column in `tracks`
    int columns = 0;
    for (const auto& [point, track] : tracks_)
      columns += static_cast<int>(track.observations.size());
    Eigen::MatrixXf tracks(dims, columns);
    int c = 0;
    for (const auto& [point, track] : tracks_) {
      ids.push_back(point);
      first.push_back(c);
      for (const Observation& o : track.observations)
        tracks.col(c++) = Unit(o.features->descriptors.col(o.keypoint));
    }
    first.push_back(c);
    const float ratio2 = static_cast<float>(options.direct_ratio * options.direct_ratio);
    const float max_distance2 = static_cast<float>(2 - 2 * std::cos(options.max_angle_rad));
    std::map<int64_t, std::pair<float, int>> chosen;  // per point: the nearest keypoint
    constexpr int kBlock = 256;
    for (int begin = 0; begin < query_.size() && !ids.empty(); begin += kBlock) {
      const int n = std::min(kBlock, query_.size() - begin);
      Eigen::MatrixXf block(dims, n);
      for (int k = 0; k < n; ++k) block.col(k) = Unit(query_.descriptors.col(begin + k));
      const Eigen::MatrixXf similarity = block.transpose() * tracks;  // n x columns
      for (int k = 0; k < n; ++k) {
        float best = std::numeric_limits<float>::infinity(), second = best;
        int best_p = -1;
        for (size_t p = 0; p < ids.size(); ++p) {
          const float distance =
              2.f - 2.f * similarity.row(k).segment(first[p], first[p + 1] - first[p]).maxCoeff();
          if (distance < best) {
            second = best;
            best = distance;
            best_p = static_cast<int>(p);
          } else if (distance < second) {
            second = distance;
          }
        }
        if (best_p < 0 || !(best <= max_distance2) ||
            !(best < ratio2 * second || std::isinf(second)))
          continue;
        auto [it, inserted] = chosen.try_emplace(ids[best_p], best, begin + k);
        if (!inserted && best < it->second.first) it->second = {best, begin + k};
      }
    }
    std::vector<std::pair<int, int64_t>> out;
    for (const auto& [point, choice] : chosen) out.emplace_back(choice.second, point);
    std::sort(out.begin(), out.end());
    return out;
  }

 private:
  struct Observation {
    const LocalFeatures* features;
    int keypoint;
  };
  struct Track {
    const Eigen::Vector3d* xyz = nullptr;  // the point's
    std::vector<Observation> observations;
  };

  // (Clamped before the cast: keypoints far outside the image fall into the border cells.)
  std::pair<int, int> CellOf(const Eigen::Vector2d& pixel) const {
    const double cx = std::clamp(pixel.x() / r_, 0.0, static_cast<double>(columns_ - 1));
    const double cy = std::clamp(pixel.y() / r_, 0.0, static_cast<double>(rows_ - 1));
    return {static_cast<int>(cx), static_cast<int>(cy)};
  }

  // A descriptor scaled to unit length (zero where it has none).
  template <typename A>
  static Eigen::VectorXf Unit(const A& a) {
    const float norm = a.norm();
    return norm > 0 ? Eigen::VectorXf(a / norm) : Eigen::VectorXf::Zero(a.size());
  }

  // Squared distance between unit descriptors, 2 - 2 cos(angle) (chunklet means are shorter
  // than 1: normalized here).
  template <typename A, typename B>
  static float UnitDistance2(const A& a, const B& b) {
    const float na = a.norm(), nb = b.norm();
    if (!(na > 0 && nb > 0)) return std::numeric_limits<float>::infinity();
    return 2.f - 2.f * a.dot(b) / (na * nb);
  }

  const LocalFeatures& query_;
  const Camera& camera_;
  double r_;
  std::map<int64_t, Track> tracks_;
  int columns_ = 1, rows_ = 1;
  std::vector<std::vector<int>> cells_;
  std::vector<Eigen::Vector2d> pixels_;
};

}  // namespace

std::vector<std::pair<int, int64_t>> GuidedCorrespondences(const LocalProblem& problem,
                                                           const ColmapModel& model,
                                                           const Rigid3d& cam_from_world,
                                                           const GuidedMatchOptions& options) {
  return GuidedMatchIndex(problem, model, options.radius_px).Match(cam_from_world, options);
}

std::vector<std::pair<int, int64_t>> DirectCorrespondences(const LocalProblem& problem,
                                                           const ColmapModel& model,
                                                           const GuidedMatchOptions& options) {
  return GuidedMatchIndex(problem, model, options.radius_px).Direct(options);
}

bool RegisterQueryByPnp(const LocalProblem& problem, const AbsolutePoseOptions& options,
                        int min_inliers, ColmapModel* triangulated, QueryPnp* attempt,
                        const GuidedMatchOptions& guided) {
  WallTimer timer;
  const LocalFeatures& query = problem.features->at(0);
  const Camera& camera = *problem.cameras.at(0);
  // (query keypoint, point id), each once.
  std::vector<std::pair<int, int64_t>> links;
  for (const LocalPair& pair : *problem.pairs) {
    if (pair.a != 0) continue;
    const ColmapImage* image = triangulated->FindImage(problem.images.at(pair.b));
    if (!image) continue;
    const std::vector<int32_t>& m = pair.inliers.matches0;
    for (size_t k = 0; k < m.size(); ++k) {
      if (m[k] < 0 || static_cast<size_t>(m[k]) >= image->point3d_ids.size()) continue;
      const int64_t id = image->point3d_ids[m[k]];
      if (id >= 0 && triangulated->points.count(id)) links.emplace_back(static_cast<int>(k), id);
    }
  }
  std::sort(links.begin(), links.end());
  links.erase(std::unique(links.begin(), links.end()), links.end());
  auto estimate = [&] {
    std::vector<Eigen::Vector2d> points2d;
    std::vector<Eigen::Vector3d> points3d;
    for (const auto& [k, id] : links) {
      const Eigen::Vector2d pixel = query.keypoints.row(k).cast<double>();
      points2d.push_back(camera.CamFromImg(ColmapFromHlocPixel(pixel)));
      points3d.push_back(triangulated->points.at(id).xyz);
    }
    return EstimateAbsolutePose(points2d, points3d, camera.MeanFocal(), options);
  };
  attempt->correspondences = static_cast<int>(links.size());
  attempt->pose = estimate();
  const std::set<std::pair<int, int64_t>> verified(links.begin(), links.end());
  std::optional<GuidedMatchIndex> index;  // built once, where a round runs
  // Adds `found` to the links, new on both sides: a keypoint or a point already linked keeps
  // its links, so that no feature or point is counted twice among the inliers. Then P3P again
  // where something was added; the count added.
  auto add = [&](const std::vector<std::pair<int, int64_t>>& found) {
    std::set<int> keypoints;
    std::set<int64_t> points;
    for (const auto& [k, id] : links) {
      keypoints.insert(k);
      points.insert(id);
    }
    int added = 0;
    for (const auto& [k, id] : found) {
      if (keypoints.count(k) || points.count(id)) continue;
      links.emplace_back(k, id);
      keypoints.insert(k);
      points.insert(id);
      ++added;
    }
    std::sort(links.begin(), links.end());
    if (added > 0) attempt->pose = estimate();
    return added;
  };
  auto verified_inliers = [&] {
    int count = 0;
    for (size_t c = 0; c < links.size() && c < attempt->pose.inliers.size(); ++c)
      if (attempt->pose.inliers[c] && verified.count(links[c])) ++count;
    return count;
  };
  auto pose_inliers = [&] { return attempt->pose.status == "ok" ? attempt->pose.num_inliers : 0; };
  // Direct matching where the verified matches give too little to guide from.
  const int guide_from = guided.radius_px > 0 ? guided.min_inliers : min_inliers;
  if (guided.direct_ratio > 0 && pose_inliers() < guide_from) {
    GuidedRound record;
    record.inliers_before = pose_inliers();
    index.emplace(problem, *triangulated, guided.radius_px);
    const std::vector<std::pair<int, int64_t>> found = index->Direct(guided);
    record.matches = static_cast<int>(found.size());
    record.added = add(found);
    record.inliers = pose_inliers();
    record.verified_inliers = verified_inliers();
    attempt->direct = record;
  }
  // Guided matching from a pose that has some support but too little.
  for (int round = 0; guided.radius_px > 0 && round < guided.rounds; ++round) {
    const AbsolutePoseResult& pose = attempt->pose;
    if (pose.status != "ok" || pose.num_inliers >= min_inliers ||
        pose.num_inliers < guided.min_inliers)
      break;
    GuidedRound record;
    record.inliers_before = pose.num_inliers;
    if (!index) index.emplace(problem, *triangulated, guided.radius_px);
    const std::vector<std::pair<int, int64_t>> found = index->Match(pose.cam_from_world, guided);
    record.matches = static_cast<int>(found.size());
    record.added = add(found);
    record.inliers = attempt->pose.num_inliers;
    record.verified_inliers = verified_inliers();
    attempt->guided.push_back(record);
    if (record.added == 0 || record.inliers <= record.inliers_before) break;
  }
  attempt->seconds = timer.Seconds();
  if (attempt->pose.status != "ok" || attempt->pose.num_inliers < min_inliers) return false;

  // The query joins the model: a camera and an image of its own, inliers linked.
  ColmapImage image;
  image.image_id = triangulated->images.empty() ? 1 : triangulated->images.rbegin()->first + 1;
  image.camera_id = triangulated->cameras.empty() ? 1 : triangulated->cameras.rbegin()->first + 1;
  image.name = problem.images.at(0);
  image.cam_from_world = attempt->pose.cam_from_world;
  image.points2d.resize(query.size());
  image.point3d_ids.assign(query.size(), -1);
  for (int k = 0; k < query.size(); ++k)
    image.points2d[k] = ColmapFromHlocPixel(query.keypoints.row(k).cast<double>());
  for (size_t c = 0; c < links.size(); ++c) {
    const auto [k, id] = links[c];
    if (attempt->pose.inliers[c] && image.point3d_ids[k] < 0) image.point3d_ids[k] = id;
  }
  triangulated->cameras[image.camera_id] = camera;
  triangulated->images[image.image_id] = std::move(image);
  return true;
}

std::vector<std::string> SelectLocalImages(const std::vector<std::string>& shortlist,
                                           const std::map<std::string, DatabaseImage>& database,
                                           const Eigen::Vector3d& anchor_centre,
                                           const LocalSelectionOptions& options,
                                           const std::optional<Eigen::Vector3d>& anchor_axis,
                                           int* filled) {
  if (filled) *filled = 0;
  const double min_cos = std::cos(options.max_view_angle_deg * M_PI / 180);
  const std::optional<Eigen::Vector3d> axis_unit =
      anchor_axis ? std::optional<Eigen::Vector3d>(anchor_axis->normalized()) : std::nullopt;
  // The distance of a usable image to the anchor, or nothing.
  auto usable = [&](const DatabaseImage& image) -> std::optional<double> {
    if (!image.position || !image.camera || (options.require_pose && !image.pose)) return {};
    const double d = (image.position->head<2>() - anchor_centre.head<2>()).norm();
    if (d > options.radius_m) return {};
    if (options.max_view_angle_deg > 0 && axis_unit && image.pose) {
      const Eigen::Vector3d axis = image.pose->rotation.conjugate() * Eigen::Vector3d::UnitZ();
      if (axis.dot(*axis_unit) < min_cos) return {};
    }
    return d;
  };
  std::vector<std::string> selected;
  int considered = 0;
  for (const std::string& name : shortlist) {
    if (considered++ >= options.top_n || static_cast<int>(selected.size()) >= options.max_images)
      break;
    auto found = database.find(name);
    if (found != database.end() && usable(found->second)) selected.push_back(name);
  }
  const int fill = std::min(options.spatial_fill, options.max_images);
  if (static_cast<int>(selected.size()) >= fill) return selected;
  const std::set<std::string> taken(selected.begin(), selected.end());
  std::vector<std::pair<double, std::string>> others;
  for (const auto& [name, image] : database) {
    if (taken.count(name)) continue;
    if (auto d = usable(image)) others.emplace_back(*d, name);
  }
  std::sort(others.begin(), others.end());
  for (const auto& [d, name] : others) {
    if (static_cast<int>(selected.size()) >= fill) break;
    selected.push_back(name);
    if (filled) ++*filled;
  }
  return selected;
}

void MatchPairs(const std::vector<LocalFeatures>& features,
                const std::vector<const Camera*>& cameras, const LocalMatchOptions& options,
                std::vector<LocalPair>* pairs, Progress* progress) {
  std::map<int, std::vector<LocalPair*>> by_first;
  for (LocalPair& p : *pairs) by_first[p.a].push_back(&p);
  std::vector<int> firsts;
  for (const auto& [i, partners] : by_first) firsts.push_back(i);
  // Each image is indexed once (as the query in vloc-rerank) and matched to its partners.
  ParallelFor(static_cast<int>(firsts.size()), options.threads, [&](int f) {
    const int a = firsts[f];
    const QueryMatcher matcher(features[a].descriptors, options.match);
    for (LocalPair* p : by_first.at(a)) {
      const VerifyResult v = MatchAndVerify(matcher, features[a], features[p->b], cameras[a],
                                            cameras[p->b], options.verify);
      p->inliers = v.inliers;
      p->num_inliers = v.num_inliers;
      if (progress) progress->Tick();
    }
  });
}

LocalMatching MatchLocalProblem(const std::vector<LocalFeatures>& features,
                                const std::vector<const Camera*>& cameras,
                                std::vector<std::optional<Matches>> verified_query_matches,
                                const LocalMatchOptions& options) {
  const size_t n = features.size();
  LocalMatching out;
  // Query-database pairs: reused where vloc-rerank verified them, matched here otherwise.
  std::vector<LocalPair> query_pairs(n > 0 ? n - 1 : 0);
  for (size_t i = 1; i < n; ++i) {
    LocalPair& p = query_pairs[i - 1];
    p.a = 0, p.b = static_cast<int>(i);
    if (i - 1 < verified_query_matches.size() && verified_query_matches[i - 1]) {
      p.inliers = std::move(*verified_query_matches[i - 1]);
      p.num_inliers = p.inliers.NumMatches();
      p.reused = true;
      ++out.query_pairs_reused;
    }
  }
  auto verify = [&](const QueryMatcher& matcher, int i, LocalPair* p) {
    const VerifyResult v = MatchAndVerify(matcher, features[i], features[p->b], cameras[i],
                                          cameras[p->b], options.verify);
    p->inliers = v.inliers;
    p->num_inliers = v.num_inliers;
  };
  if (n > 0) {
    const QueryMatcher matcher(features[0].descriptors, options.match);
    ParallelFor(static_cast<int>(query_pairs.size()), options.threads, [&](int k) {
      if (!query_pairs[k].reused) verify(matcher, 0, &query_pairs[k]);
    });
  }
  std::vector<LocalPair> database_pairs;
  for (size_t i = 1; i < n; ++i) {
    for (size_t j = i + 1; j < n; ++j) {
      if (options.transitive && (query_pairs[i - 1].num_inliers < options.transitive_min_matches ||
                                 query_pairs[j - 1].num_inliers < options.transitive_min_matches))
        continue;
      LocalPair p;
      p.a = static_cast<int>(i), p.b = static_cast<int>(j);
      database_pairs.push_back(std::move(p));
    }
  }
  MatchPairs(features, cameras, options, &database_pairs);

  for (LocalPair& p : query_pairs)
    if (p.num_inliers >= options.min_pair_inliers) out.pairs.push_back(std::move(p));
  out.query_pairs_verified = static_cast<int>(out.pairs.size());
  for (LocalPair& p : database_pairs)
    if (p.num_inliers >= options.min_pair_inliers) out.pairs.push_back(std::move(p));
  out.database_pairs_matched = static_cast<int>(database_pairs.size());
  out.database_pairs_verified = static_cast<int>(out.pairs.size()) - out.query_pairs_verified;
  return out;
}

namespace {

// The mapper from scratch, attempt by attempt (MapperInit), until a model contains the query:
// result->model (the largest such) and result->mapper_attempts. Returns "ok" (also when models
// exist but none has the query), "reconstruction_failed" (no attempt built a model) or
// "colmap_error" (result->message: the command and its log tail).
std::string RunMapperAttempts(const ColmapRun& run, const fs::path& ws,
                              const LocalSfmOptions& options, LocalSfmResult* result) {
  auto with_flags = [&](std::vector<std::string> args) {
    for (const std::string& flag : ColmapMapperFlags(options)) args.push_back(flag);
    return args;
  };
  const std::string& query = result->query;
  const std::string database = (ws / "database.db").string(), image_path = (ws / "images").string();
  bool any_model = false;
  for (size_t k = 0; k < options.mapper_attempts.size() && !result->model; ++k) {
    MapperAttempt attempt;
    attempt.init = options.mapper_attempts[k];
    WallTimer attempt_timer;
    const fs::path sparse = ws / ("sparse" + std::to_string(k));
    fs::create_directories(sparse);
    const MapperInit& init = attempt.init;
    const int code = RunColmap(
        run, "mapper",
        // A local model has ~10-20 images: COLMAP's default minimum model size (10) would
        // discard most of them.
        with_flags({"--database_path", database, "--image_path", image_path, "--output_path",
                    sparse.string(), "--Mapper.min_model_size", "3", "--Mapper.init_min_tri_angle",
                    FormatDouble(init.min_tri_angle_deg), "--Mapper.init_min_num_inliers",
                    std::to_string(init.min_num_inliers), "--Mapper.init_max_forward_motion",
                    FormatDouble(init.max_forward_motion)}),
        &result->message);
    if (code != 0) {
      // COLMAP 3.8's mapper exits 1 when it finds no initial pair: a failed reconstruction
      // (retried, or the query falls back), not a broken tool.
      attempt.status = result->message.find("failed to create sparse model") != std::string::npos
                           ? "no_initial_pair"
                           : "colmap_error";
    } else {
      // Models sparse<k>/0, sparse<k>/1, ...: the largest one that contains the query.
      for (const auto& entry : fs::directory_iterator(sparse)) {
        if (!entry.is_directory() ||
            entry.path().filename().string().find("_txt") != std::string::npos)
          continue;
        ColmapModel m = ReadColmapModelAnyFormat(run, entry.path());
        ++attempt.models;
        attempt.images_registered =
            std::max(attempt.images_registered, static_cast<int>(m.images.size()));
        if (m.FindImage(query) &&
            (!result->model || m.images.size() > result->model->images.size()))
          result->model = std::move(m);
      }
      any_model |= attempt.models > 0;
      if (result->model) {
        attempt.images_registered = static_cast<int>(result->model->images.size());
        result->message.clear();
      }
      attempt.status = result->model ? "ok" : "no_query_model";
    }
    attempt.seconds = attempt_timer.Seconds();
    result->mapper_attempts.push_back(attempt);
    if (attempt.status == "colmap_error") return "colmap_error";
  }
  // A model without the query is "ok" with no model (the query is not registered).
  return result->model || any_model ? "ok" : "reconstruction_failed";
}

}  // namespace

LocalSfmResult ReconstructLocalProblem(const LocalProblem& problem,
                                       const LocalSfmOptions& options) {
  LocalSfmResult result;
  WallTimer phase;
  const fs::path root =
      options.workspace_root.empty() ? fs::temp_directory_path() : options.workspace_root;
  const std::string& query = problem.images.at(0);
  result.query = query;
  const ScopedWorkspace workspace(root, "lr", query + options.workspace_tag,
                                  options.keep_workspace);
  const fs::path& ws = workspace.path();
  result.workspace = ws;
  fs::create_directories(ws / "images");
  ImportLocalProblem(problem, options, ws);
  result.import_seconds = phase.Seconds();

  phase.Restart();
  ColmapRun run;
  run.executable = options.colmap;
  run.log = ws / "colmap.log";
  const std::string database = (ws / "database.db").string(), image_path = (ws / "images").string();
  auto with_flags = [&](std::vector<std::string> args) {
    for (const std::string& flag : ColmapMapperFlags(options)) args.push_back(flag);
    return args;
  };
  auto fail = [&](const std::string& status) {
    result.status = status;
    result.reconstruction_seconds = phase.Seconds();
    return result;
  };
  if (options.engine == LocalSfmEngine::kSfmInit) {
    fs::create_directories(ws / "triangulated");
    if (RunColmap(run, "point_triangulator",
                  with_flags({"--database_path", database, "--image_path", image_path,
                              "--input_path", (ws / "input").string(), "--output_path",
                              (ws / "triangulated").string(), "--Mapper.tri_ignore_two_view_tracks",
                              options.two_view_tracks ? "0" : "1"}),
                  &result.message) != 0) {
      if (!options.mapper_fallback) return fail("colmap_error");
      // (point_triangulator's bundle adjustment aborts on some inconsistent problems)
      const std::string status = RunMapperAttempts(run, ws, options, &result);
      if (status != "ok") return fail(status);
      result.mapper_fallback = true;
      result.reconstruction_seconds = phase.Seconds();
      return result;
    }
    ColmapModel triangulated = ReadColmapModelAnyFormat(run, ws / "triangulated");
    result.points_triangulated = static_cast<int>(triangulated.points.size());
    if (options.database_pose_sigma_m > 0) {
      // Noisy geotags: poses and points adjusted together, each pose held near its geotag
      // (a failed adjustment leaves the triangulated model as it was, recorded).
      PosePriorBaOptions ba;
      ba.sigma_m = options.database_pose_sigma_m;
      ba.sigma_deg = options.database_pose_sigma_deg;
      result.pose_prior_ba = RefineWithPosePriors(&triangulated, ba);
    }
    if (options.registrar != QueryRegistrar::kP3p) {
      fs::create_directories(ws / "registered");
      if (RunColmap(run, "image_registrator",
                    with_flags({"--database_path", database, "--input_path",
                                (ws / "triangulated").string(), "--output_path",
                                (ws / "registered").string()}),
                    &result.message) != 0)
        return fail("colmap_error");
      result.model = ReadColmapModelAnyFormat(run, ws / "registered");
      if (result.model->FindImage(query)) result.registered_by = "colmap";
    }
    if (result.registered_by.empty() && options.registrar != QueryRegistrar::kColmap) {
      result.pnp.emplace();
      if (RegisterQueryByPnp(problem, options.pnp, options.min_pnp_inliers, &triangulated,
                             &*result.pnp, options.guided)) {
        result.registered_by = "p3p";
        result.model = std::move(triangulated);
      } else if (!result.model) {
        result.model = std::move(triangulated);  // without the query
      }
    }
    // With database poses that disagree with the images (GPS-noisy geotags), the same problem
    // from scratch: a model in its own frame, which vloc-geo-register fits to the geotags.
    if (result.registered_by.empty() && options.mapper_fallback) {
      result.model.reset();
      const std::string status = RunMapperAttempts(run, ws, options, &result);
      if (status != "ok") return fail(status);
      result.mapper_fallback = true;
    }
  } else {
    const std::string status = RunMapperAttempts(run, ws, options, &result);
    if (status != "ok") return fail(status);
  }
  result.reconstruction_seconds = phase.Seconds();
  return result;
}

std::string MapperInit::ToString() const {
  return FormatDouble(min_tri_angle_deg) + "/" + std::to_string(min_num_inliers) + "/" +
         FormatDouble(max_forward_motion);
}

std::pair<std::string, std::string> ParseMapperOption(const std::string& text) {
  const size_t eq = text.find('=');
  const std::string key = eq == std::string::npos ? "" : text.substr(0, eq);
  const std::string value = eq == std::string::npos ? "" : text.substr(eq + 1);
  auto word = [](const std::string& t, const char* extra) {
    return !t.empty() && std::all_of(t.begin(), t.end(), [&](char c) {
      return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || std::strchr(extra, c);
    });
  };
  if (!word(key, "") || !word(value, ".-+"))
    throw UsageError("--mapper-option '" + text +
                     "': expected KEY=VALUE of COLMAP's Mapper options, e.g. "
                     "abs_pose_min_num_inliers=15");
  return {key, value};
}

MapperInit ParseMapperInit(const std::string& text) {
  MapperInit init;
  char extra = 0;
  if (std::sscanf(text.c_str(), "%lf/%d/%lf%c", &init.min_tri_angle_deg, &init.min_num_inliers,
                  &init.max_forward_motion, &extra) != 3 ||
      !(init.min_tri_angle_deg > 0 && init.min_tri_angle_deg < 90) || init.min_num_inliers < 5 ||
      !(init.max_forward_motion > 0 && init.max_forward_motion <= 1))
    throw UsageError("--mapper-init '" + text +
                     "': expected ANGLE/INLIERS/FORWARD, e.g. 16/100/0.95 (angle in (0, 90) "
                     "degrees, inliers >= 5, forward motion in (0, 1])");
  return init;
}

std::string LocalWorkspaceName(const std::string& query) { return WorkspaceName("lr", query); }

int RemoveStaleWorkspaces(const fs::path& root) { return RemoveStaleWorkspaces(root, "lr"); }

}  // namespace vloc
