#include "common/localize/global_model.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>

#include "common/colmap/colmap.h"
#include "common/util/error.h"
#include "common/util/logging.h"
#include "common/util/resources.h"
#include "common/util/workspace.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

// Integer cell of a coordinate.
int64_t Cell(double v, double size) { return static_cast<int64_t>(std::floor(v / size)); }

// Restricted searches over fewer points than this are exact (blocks of 512 query rows: at most
// 60 MB of distances per thread). On city-small (top-20: a median 5,950 points) exact search
// gave 86.0% at 5 m / 5 deg in 0.13 s per query, a k-means tree 84.0% in 0.34 s.
constexpr Eigen::Index kExactBelow = 30000;

std::string JoinLines(const std::vector<std::string>& lines) {
  std::string out;
  for (size_t i = 0; i < lines.size(); ++i) out += (i ? "\n" : "") + lines[i];
  return out;
}

std::vector<std::string> SplitLines(const std::string& text) {
  std::vector<std::string> out;
  if (text.empty()) return out;
  std::stringstream in(text);
  for (std::string line; std::getline(in, line, '\n');) out.push_back(line);
  return out;
}

}  // namespace

std::vector<std::pair<int, int>> GeotagPairs(const std::vector<Eigen::Vector3d>& centres,
                                             const std::vector<Eigen::Vector3d>& axes,
                                             const ModelPairOptions& options) {
  if (centres.size() != axes.size()) throw Error("GeotagPairs: centres and axes differ in size");
  const double min_cos = std::cos(options.max_view_angle_deg * M_PI / 180);
  const double r = options.radius_m;
  // A grid of radius-sized cells: candidates lie in the 3 x 3 cells around an image.
  std::map<std::pair<int64_t, int64_t>, std::vector<int>> grid;
  for (size_t i = 0; i < centres.size(); ++i)
    grid[{Cell(centres[i].x(), r), Cell(centres[i].y(), r)}].push_back(static_cast<int>(i));
  std::vector<std::pair<int, int>> pairs;
  for (size_t i = 0; i < centres.size(); ++i) {
    const int64_t cx = Cell(centres[i].x(), r), cy = Cell(centres[i].y(), r);
    std::vector<std::pair<double, int>> near;
    for (int64_t dx = -1; dx <= 1; ++dx) {
      for (int64_t dy = -1; dy <= 1; ++dy) {
        auto cell = grid.find({cx + dx, cy + dy});
        if (cell == grid.end()) continue;
        for (int j : cell->second) {
          if (j == static_cast<int>(i)) continue;
          const double d = (centres[j].head<2>() - centres[i].head<2>()).norm();
          if (d > r || axes[i].normalized().dot(axes[j].normalized()) < min_cos) continue;
          near.emplace_back(d, j);
        }
      }
    }
    std::sort(near.begin(), near.end());
    for (size_t k = 0; k < near.size() && static_cast<int>(k) < options.neighbours; ++k) {
      const int j = near[k].second;
      pairs.emplace_back(std::min<int>(i, j), std::max<int>(i, j));
    }
  }
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  return pairs;
}

std::vector<ModelTile> PlanModelTiles(const std::vector<Eigen::Vector3d>& centres,
                                      const ModelTileOptions& options) {
  const double inf = std::numeric_limits<double>::infinity();
  if (options.size_m <= 0) {
    ModelTile all;
    all.name = "all";
    all.min = Eigen::Vector2d(-inf, -inf), all.max = Eigen::Vector2d(inf, inf);
    all.images.resize(centres.size());
    std::iota(all.images.begin(), all.images.end(), 0);
    all.owned_images = static_cast<int>(centres.size());
    return centres.empty() ? std::vector<ModelTile>{} : std::vector<ModelTile>{all};
  }
  const double s = options.size_m;
  std::map<std::pair<int64_t, int64_t>, ModelTile> tiles;
  for (const Eigen::Vector3d& c : centres) {
    const std::pair<int64_t, int64_t> key{Cell(c.x(), s), Cell(c.y(), s)};
    ModelTile& t = tiles[key];
    ++t.owned_images;
    if (t.name.empty()) {
      t.name = "tile_" + std::to_string(key.first) + "_" + std::to_string(key.second);
      t.min = Eigen::Vector2d(key.first * s, key.second * s);
      t.max = t.min + Eigen::Vector2d(s, s);
    }
  }
  const int64_t reach = static_cast<int64_t>(std::ceil(options.margin_m / s));
  for (size_t i = 0; i < centres.size(); ++i) {
    const Eigen::Vector2d c = centres[i].head<2>();
    const int64_t cx = Cell(c.x(), s), cy = Cell(c.y(), s);
    for (int64_t dx = -reach; dx <= reach; ++dx) {
      for (int64_t dy = -reach; dy <= reach; ++dy) {
        auto t = tiles.find({cx + dx, cy + dy});
        if (t == tiles.end()) continue;
        // Distance from the image to the cell's rectangle.
        const Eigen::Vector2d nearest = c.cwiseMax(t->second.min).cwiseMin(t->second.max);
        if ((nearest - c).norm() <= options.margin_m)
          t->second.images.push_back(static_cast<int>(i));
      }
    }
  }
  std::vector<ModelTile> out;
  for (auto& [key, tile] : tiles) out.push_back(std::move(tile));
  std::sort(out.begin(), out.end(),
            [](const ModelTile& a, const ModelTile& b) { return a.name < b.name; });
  return out;
}

void ModelPoints::Check(const std::string& where) const {
  const size_t n = xyz.size();
  auto fail = [&](const std::string& what) { throw FormatError(where, what); };
  if (error.size() != n)
    fail("error has " + std::to_string(error.size()) + " values for " + std::to_string(n) +
         " points");
  if (static_cast<size_t>(descriptors.cols()) != n)
    fail("descriptors have " + std::to_string(descriptors.cols()) + " columns for " +
         std::to_string(n) + " points");
  if (track_offsets.size() != n + 1 || track_offsets.front() != 0)
    fail("track_offsets must hold N + 1 values starting at 0");
  for (size_t i = 0; i < n; ++i)
    if (track_offsets[i + 1] < track_offsets[i]) fail("track_offsets decrease");
  if (track_images.size() != static_cast<size_t>(track_offsets.back()) ||
      track_keypoints.size() != track_images.size())
    fail("the tracks' arrays disagree with track_offsets");
  for (size_t k = 0; k < track_images.size(); ++k) {
    if (track_images[k] < 0 || static_cast<size_t>(track_images[k]) >= images.size())
      fail("a track refers to image " + std::to_string(track_images[k]) + " of " +
           std::to_string(images.size()));
    if (track_keypoints[k] < 0) fail("a track has a negative keypoint index");
  }
  for (const Eigen::Vector3d& p : xyz)
    if (!p.allFinite()) fail("a point is not finite");
  if (!descriptors.allFinite()) fail("a descriptor is not finite");
}

namespace {

// Appends everything of `other` but its descriptors to `all`, its image indices remapped
// through `index` (all's image -> its index, kept up to date here).
void AppendTracks(const ModelPoints& other, std::map<std::string, int>* index, ModelPoints* all) {
  std::vector<std::string>& images = all->images;
  std::vector<int32_t>& track_offsets = all->track_offsets;
  std::vector<int32_t>& track_images = all->track_images;
  std::vector<int32_t>& track_keypoints = all->track_keypoints;
  std::vector<int> remap(other.images.size());
  for (size_t i = 0; i < other.images.size(); ++i) {
    auto [it, inserted] = index->emplace(other.images[i], static_cast<int>(images.size()));
    if (inserted) images.push_back(other.images[i]);
    remap[i] = it->second;
  }
  if (track_offsets.empty()) track_offsets.push_back(0);
  const int32_t base = track_offsets.back();
  for (size_t i = 1; i < other.track_offsets.size(); ++i)
    track_offsets.push_back(base + other.track_offsets[i]);
  for (int32_t k : other.track_images) track_images.push_back(remap[k]);
  track_keypoints.insert(track_keypoints.end(), other.track_keypoints.begin(),
                         other.track_keypoints.end());
  all->xyz.insert(all->xyz.end(), other.xyz.begin(), other.xyz.end());
  all->error.insert(all->error.end(), other.error.begin(), other.error.end());
}

}  // namespace

void ModelPoints::Append(const ModelPoints& other) { *this = Concatenate({this, &other}); }

ModelPoints ModelPoints::Concatenate(const std::vector<const ModelPoints*>& parts,
                                     const std::function<void(size_t)>& copied,
                                     DescriptorRows* rows) {
  ModelPoints all;
  all.track_offsets = {0};
  Eigen::Index dim = -1;  // of the parts with points (an empty tile may say 0)
  for (const ModelPoints* p : parts) {
    if (p->size() == 0) continue;
    if (dim >= 0 && p->descriptors.rows() != dim)
      throw Error("model tiles have descriptors of different dimensions");
    dim = p->descriptors.rows();
  }
  std::map<std::string, int> index;
  for (const ModelPoints* p : parts) AppendTracks(*p, &index, &all);
  // The descriptors are allocated once: appending tile by tile would copy the growing matrix
  // for every tile.
  if (rows)
    rows->resize(all.size(), std::max<Eigen::Index>(dim, 0));
  else
    all.descriptors.resize(std::max<Eigen::Index>(dim, 0), all.size());
  Eigen::Index column = 0;
  for (size_t k = 0; k < parts.size(); ++k) {
    const ModelPoints* p = parts[k];
    if (p->size() > 0) {
      if (rows)
        rows->middleRows(column, p->size()) = p->descriptors.transpose();
      else
        all.descriptors.middleCols(column, p->size()) = p->descriptors;
      column += p->size();
    }
    if (copied) copied(k);
  }
  return all;
}

ModelTileResult TriangulateTile(const ModelTile& tile,
                                const std::vector<std::pair<int, int>>& pairs,
                                const ModelDatabase& database, const ModelBuildOptions& options) {
  ModelTileResult result;
  const int n = static_cast<int>(tile.images.size());
  result.images = n;
  WallTimer phase;
  std::map<int, int> local;  // database index -> index in the tile
  LocalProblem problem;
  std::vector<LocalFeatures> features(n);
  for (int k = 0; k < n; ++k) {
    const int i = tile.images[k];
    local[i] = k;
    problem.images.push_back(database.names.at(i));
    problem.files.push_back(database.files.at(i));
    problem.cameras.push_back(database.cameras.at(i));
    problem.poses.push_back(database.poses.at(i));
    features[k] = ReadLocalFeatures(*database.features, database.names[i]);
  }
  result.import_seconds = phase.Seconds();

  phase.Restart();
  std::vector<LocalPair> candidates;
  for (const auto& [i, j] : pairs) {
    auto a = local.find(i), b = local.find(j);
    if (a == local.end() || b == local.end()) continue;
    LocalPair p;
    p.a = a->second, p.b = b->second;
    candidates.push_back(std::move(p));
  }
  {
    Progress progress("match " + tile.name, candidates.size());
    MatchPairs(features, problem.cameras, options.match, &candidates, &progress);
  }
  std::vector<LocalPair> kept;
  for (LocalPair& p : candidates)
    if (p.num_inliers >= options.match.min_pair_inliers) kept.push_back(std::move(p));
  result.pairs_matched = static_cast<int>(candidates.size());
  result.pairs_verified = static_cast<int>(kept.size());
  result.matching_seconds = phase.Seconds();
  auto fail = [&](const std::string& status, const std::string& message) {
    result.status = status;
    result.message = message;
    result.points = ModelPoints();
    result.points.track_offsets = {0};
    result.points.images = problem.images;
    return result;
  };
  if (kept.empty())
    return fail("no_pairs", "no verified pair among " + std::to_string(candidates.size()) +
                                " geotag pairs of " + std::to_string(n) + " images");

  phase.Restart();
  VLOC_LOG(Info) << tile.name << ": colmap point_triangulator over " << n << " images, "
                 << kept.size() << " verified pairs";
  problem.features = &features;
  problem.pairs = &kept;
  const fs::path root =
      options.sfm.workspace_root.empty() ? fs::temp_directory_path() : options.sfm.workspace_root;
  const ScopedWorkspace workspace(root, "gm", tile.name, options.sfm.keep_workspace);
  const fs::path& ws = workspace.path();
  fs::create_directories(ws / "images");
  fs::create_directories(ws / "triangulated");
  ImportColmapWorkspace(problem, options.sfm.geometry, 0, ws);
  ColmapRun run;
  run.executable = options.sfm.colmap;
  run.log = ws / "colmap.log";
  std::vector<std::string> args = {"--database_path",
                                   (ws / "database.db").string(),
                                   "--image_path",
                                   (ws / "images").string(),
                                   "--input_path",
                                   (ws / "input").string(),
                                   "--output_path",
                                   (ws / "triangulated").string(),
                                   "--Mapper.tri_ignore_two_view_tracks",
                                   options.sfm.two_view_tracks ? "0" : "1"};
  for (const std::string& flag : ColmapMapperFlags(options.sfm)) args.push_back(flag);
  std::string message;
  if (RunColmap(run, "point_triangulator", args, &message) != 0) {
    result.triangulation_seconds = phase.Seconds();
    return fail("colmap_error", message);
  }
  const ColmapModel model = ReadColmapModelAnyFormat(run, ws / "triangulated");
  VLOC_LOG(Info) << tile.name << ": " << model.points.size() << " points triangulated from "
                 << kept.size() << " pairs in " << phase.Seconds() << " s";

  // Tracks from the images' observations, then the points inside the cell with their mean
  // descriptors.
  std::map<std::string, int> by_name;
  std::vector<Eigen::Vector2d> centres(n);
  for (int k = 0; k < n; ++k) {
    by_name[problem.images[k]] = k;
    centres[k] = CameraCenter(problem.poses[k].value()).head<2>();
  }
  std::map<int64_t, std::vector<std::pair<int, int>>> tracks;
  for (const auto& [id, image] : model.images) {
    auto k = by_name.find(image.name);
    if (k == by_name.end()) continue;
    for (size_t t = 0; t < image.point3d_ids.size(); ++t)
      if (image.point3d_ids[t] >= 0)
        tracks[image.point3d_ids[t]].emplace_back(k->second, static_cast<int>(t));
  }
  ModelPoints& points = result.points;
  points.images = problem.images;
  points.track_offsets = {0};
  const int dim = static_cast<int>(features.front().descriptors.rows());
  std::vector<Eigen::VectorXf> means;
  for (const auto& [id, point] : model.points) {
    auto track = tracks.find(id);
    if (track == tracks.end() || track->second.size() < 2) continue;
    // The point's place: the mean of its cameras' centres (a facade point lies metres away
    // from the street its cameras stand on, often in a cell without cameras).
    Eigen::Vector2d xy = Eigen::Vector2d::Zero();
    for (const auto& [k, t] : track->second) xy += centres[k];
    xy /= static_cast<double>(track->second.size());
    if ((xy.array() < tile.min.array()).any() || (xy.array() >= tile.max.array()).any()) continue;
    Eigen::VectorXf sum = Eigen::VectorXf::Zero(dim);
    double norms = 0;
    for (const auto& [k, t] : track->second) {
      const auto d = features[k].descriptors.col(t);
      sum += d;
      norms += d.norm();
      points.track_images.push_back(k);
      points.track_keypoints.push_back(t);
    }
    // The mean shrinks towards the origin as the views disagree: rescaled to the views' mean
    // norm, it is compared with query descriptors on their scale (unit norm for RootSIFT).
    const double norm = sum.norm();
    if (norm > 0) sum *= static_cast<float>(norms / track->second.size() / norm);
    means.push_back(std::move(sum));
    points.xyz.push_back(point.xyz);
    points.error.push_back(static_cast<float>(point.error));
    points.track_offsets.push_back(static_cast<int32_t>(points.track_images.size()));
  }
  points.descriptors.resize(dim, static_cast<Eigen::Index>(means.size()));
  for (size_t i = 0; i < means.size(); ++i) points.descriptors.col(i) = means[i];
  result.triangulation_seconds = phase.Seconds();
  if (points.size() != static_cast<int>(model.points.size()))
    VLOC_LOG(Info) << tile.name << ": " << points.size() << " of them kept (their cameras' mean "
                   << "centre in the tile's cell, at least two views)";
  return result;
}

void WriteModelTile(H5File& file, const std::string& tile, const ModelTileResult& result) {
  const ModelPoints& p = result.points;
  const uint64_t n = p.xyz.size();
  std::vector<double> xyz;
  for (const Eigen::Vector3d& v : p.xyz) xyz.insert(xyz.end(), {v.x(), v.y(), v.z()});
  file.WriteDouble(tile + "/xyz", {n, 3}, xyz.data());
  file.WriteFloat(tile + "/error", {n}, p.error.data());
  file.WriteFloat(tile + "/descriptors", {static_cast<uint64_t>(p.descriptors.rows()), n},
                  p.descriptors.data());
  file.WriteInt32(tile + "/track_offsets", {n + 1}, p.track_offsets.data());
  file.WriteInt32(tile + "/track_images", {p.track_images.size()}, p.track_images.data());
  file.WriteInt32(tile + "/track_keypoints", {p.track_keypoints.size()}, p.track_keypoints.data());
  file.WriteText(tile + "/images", JoinLines(p.images));
  file.WriteText(tile + "/status", result.status);
  file.WriteText(tile + "/message", result.message);
  const std::vector<int32_t> counts = {result.images, result.pairs_matched, result.pairs_verified};
  file.WriteInt32(tile + "/counts", {3}, counts.data());
}

ModelPoints ReadGlobalModel(const fs::path& path, std::vector<ModelTileInfo>* tiles,
                            DescriptorRows* rows) {
  const H5File file = OpenFeatureFile(path, kGlobalModelFormat);
  if (!file.HasRootAttribute("vloc_format"))
    throw FormatError(path.string(), "not a vloc global model (vloc-triangulate writes one)");
  std::vector<ModelPoints> parts;
  Eigen::Index dim = -1;  // of the tiles with points
  for (const std::string& tile : file.GroupsWithDataset("xyz")) {
    const std::string where = path.string() + " (tile " + tile + ")";
    std::vector<uint64_t> dims;
    ModelPoints p;
    const std::vector<double> xyz = file.ReadDouble(tile + "/xyz", &dims);
    if (dims.size() != 2 || dims[1] != 3) throw FormatError(where, "xyz must be N x 3");
    for (size_t i = 0; i + 2 < xyz.size(); i += 3)
      p.xyz.emplace_back(xyz[i], xyz[i + 1], xyz[i + 2]);
    p.error = file.ReadFloat(tile + "/error", nullptr);
    const std::vector<float> d = file.ReadFloat(tile + "/descriptors", &dims);
    if (dims.size() != 2) throw FormatError(where, "descriptors must be D x N");
    p.descriptors = Eigen::Map<const DescriptorMatrix>(d.data(), static_cast<Eigen::Index>(dims[0]),
                                                       static_cast<Eigen::Index>(dims[1]));
    p.track_offsets = file.ReadInt32(tile + "/track_offsets", nullptr);
    p.track_images = file.ReadInt32(tile + "/track_images", nullptr);
    p.track_keypoints = file.ReadInt32(tile + "/track_keypoints", nullptr);
    p.images = SplitLines(file.ReadText(tile + "/images"));
    p.Check(where);
    if (p.size() > 0 && dim >= 0 && p.descriptors.rows() != dim)
      throw FormatError(where, "descriptors of " + std::to_string(p.descriptors.rows()) +
                                   " dimensions, other tiles have " + std::to_string(dim));
    if (p.size() > 0) dim = p.descriptors.rows();
    if (tiles) {
      tiles->push_back(
          {tile, file.ReadText(tile + "/status"), file.ReadText(tile + "/message"), p.size()});
    }
    parts.push_back(std::move(p));
  }
  std::vector<const ModelPoints*> pointers;
  for (const ModelPoints& p : parts) pointers.push_back(&p);
  // Each tile's descriptors are released once copied, their pages handed back (most tiles are
  // heap blocks of under 32 MB, which free() would keep), while the model's pages are touched
  // as they are filled: the process holds the model once plus one tile, not twice.
  return ModelPoints::Concatenate(
      pointers,
      [&](size_t k) {
        parts[k].descriptors = DescriptorMatrix();
        ReturnFreedMemory();
      },
      rows);
}

const NameTable<ModelMatching>& ModelMatchingNames() {
  static const NameTable<ModelMatching> table = {{"descriptors", ModelMatching::kDescriptors},
                                                 {"image-matches", ModelMatching::kImageMatches}};
  return table;
}

ModelMatcher::ModelMatcher(const ModelPoints& model, bool build_full_index)
    : ModelMatcher(model, build_full_index ? ToRows(model.descriptors) : DescriptorRows()) {}

ModelMatcher::ModelMatcher(const ModelPoints& model, DescriptorRows rows,
                           const std::filesystem::path& index_path)
    : model_(model),
      dim_(rows.rows() > 0 ? rows.cols() : model.descriptors.rows()),
      rows_(std::move(rows)) {
  if (rows_.rows() > 0 && rows_.rows() != model.size())
    throw Error("ModelMatcher: " + std::to_string(rows_.rows()) + " descriptor rows for " +
                std::to_string(model.size()) + " points");
  for (int i = 0; i < model.size(); ++i) {
    for (int32_t o = model.track_offsets[i]; o < model.track_offsets[i + 1]; ++o) {
      observations_of_image_[model.images[model.track_images[o]]].emplace_back(
          model.track_keypoints[o], i);
    }
  }
  for (auto& [image, observations] : observations_of_image_)
    std::sort(observations.begin(), observations.end());
  // (A model of one point is searched exactly.)
  if (rows_.rows() < 2) return;
  std::string why;
  if (!index_path.empty()) {
    index_ = KnnIndex::Load(rows_, KnnIndex::Params(), index_path, &why);
    if (index_) {
      index_status_ = "loaded";
      return;
    }
    VLOC_LOG(Info) << "building the index over " << rows_.rows() << " points (" << why << ")";
  }
  index_ = std::make_unique<KnnIndex>(rows_, KnnIndex::Params());
  index_status_ = "built";
  if (index_path.empty()) return;
  try {
    index_->Save(index_path);
    index_status_ = "built, saved";
  } catch (const std::exception& e) {
    index_status_ = std::string("built, not saved: ") + e.what();
    VLOC_LOG(Warning) << "the index is not saved for the next run: " << e.what();
  }
}

ModelMatcher::~ModelMatcher() = default;

ModelMatches ModelMatcher::Match(const LocalFeatures& query, const std::vector<std::string>& images,
                                 const ModelMatchOptions& options) const {
  ModelMatches out;
  if (query.size() == 0 || model_.size() == 0) return out;
  if (query.descriptors.rows() != dim_)
    throw Error("descriptor dimensions differ: query " + std::to_string(query.descriptors.rows()) +
                ", model " + std::to_string(dim_));
  const DescriptorRows queries = ToRows(query.descriptors);
  std::vector<int> idx;
  std::vector<float> dist;
  std::vector<int> subset;  // model point of each row searched (restricted search)
  if (images.empty()) {
    if (rows_.rows() != model_.size())
      throw Error("ModelMatcher: no index over every point was built");
    out.candidate_points = model_.size();
    if (index_) {
      index_->Search(queries, 2, options.checks, &idx, &dist);
    } else {
      BruteForceKnn(rows_, queries, 2, &idx, &dist);
    }
  } else {
    for (const std::string& image : images)
      if (auto o = observations_of_image_.find(image); o != observations_of_image_.end())
        for (const auto& [keypoint, point] : o->second) subset.push_back(point);
    std::sort(subset.begin(), subset.end());
    subset.erase(std::unique(subset.begin(), subset.end()), subset.end());
    out.candidate_points = static_cast<int>(subset.size());
    if (subset.empty()) return out;
    DescriptorRows rows(static_cast<Eigen::Index>(subset.size()), queries.cols());
    for (size_t k = 0; k < subset.size(); ++k) {
      if (rows_.rows() > 0)  // model_.descriptors may be released (constructor)
        rows.row(static_cast<Eigen::Index>(k)) = rows_.row(subset[k]);
      else
        rows.row(static_cast<Eigen::Index>(k)) = model_.descriptors.col(subset[k]).transpose();
    }
    // Exact search (one matrix product) below kExactBelow points: building a k-means tree per
    // query costs more, and FLANN builds run one at a time (knn.cc).
    if (rows.rows() < kExactBelow) {
      BruteForceKnn(rows, queries, 2, &idx, &dist);
    } else {
      const KnnIndex index(rows, KnnIndex::Params());
      index.Search(queries, 2, options.checks, &idx, &dist);
    }
    for (int& i : idx)
      if (i >= 0) i = subset[i];
  }
  const bool use_ratio = options.ratio > 0 && options.ratio < 1;
  const float ratio_sq = static_cast<float>(options.ratio * options.ratio);
  // Each point keeps its closest query keypoint.
  std::map<int, std::pair<float, int>> best;
  for (int q = 0; q < query.size(); ++q) {
    const int p = idx[2 * q];
    if (p < 0) continue;
    if (use_ratio && idx[2 * q + 1] >= 0 && !(dist[2 * q] < ratio_sq * dist[2 * q + 1])) continue;
    auto [it, inserted] = best.emplace(p, std::make_pair(dist[2 * q], q));
    if (!inserted && dist[2 * q] < it->second.first) it->second = {dist[2 * q], q};
  }
  for (const auto& [p, d] : best) out.matches.emplace_back(d.second, p);
  std::sort(out.matches.begin(), out.matches.end());
  return out;
}

ModelMatches ModelMatcher::Lift(
    const std::vector<std::pair<std::string, Matches>>& image_matches) const {
  ModelMatches out;
  std::map<int, int> point_of_query;  // query keypoint -> point
  for (const auto& [image, matches] : image_matches) {
    auto observations = observations_of_image_.find(image);
    if (observations == observations_of_image_.end()) continue;
    out.candidate_points += static_cast<int>(observations->second.size());
    const auto& obs = observations->second;
    for (size_t q = 0; q < matches.matches0.size(); ++q) {
      const int t = matches.matches0[q];
      if (t < 0) continue;
      auto it = std::lower_bound(obs.begin(), obs.end(), std::make_pair(t, -1));
      if (it != obs.end() && it->first == t)
        point_of_query.emplace(static_cast<int>(q), it->second);
    }
  }
  for (const auto& [q, p] : point_of_query) out.matches.emplace_back(q, p);
  return out;
}

AbsolutePoseResult PoseFromModelMatches(const LocalFeatures& query, const Camera& camera,
                                        const ModelPoints& model, const ModelMatches& matches,
                                        const AbsolutePoseOptions& options) {
  std::vector<Eigen::Vector2d> points2d;
  std::vector<Eigen::Vector3d> points3d;
  for (const auto& [q, p] : matches.matches) {
    points2d.push_back(
        camera.CamFromImg(ColmapFromHlocPixel(query.keypoints.row(q).cast<double>())));
    points3d.push_back(model.xyz.at(p));
  }
  return EstimateAbsolutePose(points2d, points3d, camera.MeanFocal(), options);
}

}  // namespace vloc
