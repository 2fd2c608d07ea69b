#include "stages/geo_register/geo_register.h"

#include <unistd.h>

#include <map>
#include <optional>

#include "common/colmap/colmap.h"
#include "common/io/dataset_options.h"
#include "common/io/kapture.h"
#include "common/io/provenance.h"
#include "common/io/text_artifacts.h"
#include "common/util/atomic_file.h"
#include "common/util/cli.h"
#include "common/util/error.h"
#include "common/util/logging.h"
#include "common/util/workspace.h"
#include "common/util/text.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

struct Geotag {
  std::optional<Eigen::Vector3d> position;  // local geo frame
  std::optional<Rigid3d> pose;              // known cam_from_world (orientation for gravity)
  std::optional<Eigen::Vector3d> up;        // up in the camera frame, from an accelerometer
};

// Gravity in model coordinates from accelerometer readings: each camera's up (camera frame)
// turned into the model frame by its cam_from_model rotation; minus their normalized mean.
Eigen::Vector3d AccelerometerGravity(const std::vector<Eigen::Quaterniond>& cam_from_model,
                                     const std::vector<Eigen::Vector3d>& up_in_camera) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < cam_from_model.size(); ++i)
    sum += cam_from_model[i].conjugate() * up_in_camera[i];
  return -sum.normalized();
}

// COLMAP's model_aligner on the model's cameras (the peer baseline): returns the query's
// pose in the geo frame, or nullopt with `message` set.
std::optional<Rigid3d> AlignWithColmap(const fs::path& colmap, const nlohmann::json& rec,
                                       const std::map<std::string, Geotag>& tags, double max_error,
                                       std::string* message) {
  const ScopedWorkspace workspace(fs::temp_directory_path(), "geo", rec.at("name"));
  const fs::path& dir = workspace.path();
  ColmapModel m;
  m.cameras[1] = Camera::CreatePinhole(100, 100, 100, 100, 50, 50);  // centres only matter
  int id = 1;
  std::ostringstream ref;
  ref.precision(17);
  auto add = [&](const std::string& name, const Rigid3d& pose) {
    ColmapImage im;
    im.image_id = id++, im.camera_id = 1, im.name = name, im.cam_from_world = pose;
    m.images[im.image_id] = im;
  };
  add(rec.at("name"), PoseFromJson(rec.at("query").at("cam_from_frame")));
  int refs = 0;
  for (const nlohmann::json& d : rec.at("database")) {
    const std::string name = d.at("image");
    add(name, PoseFromJson(d.at("cam_from_frame")));
    auto t = tags.find(name);
    if (t != tags.end() && t->second.position) {
      ref << name << " " << t->second.position->x() << " " << t->second.position->y() << " "
          << t->second.position->z() << "\n";
      ++refs;
    }
  }
  WriteColmapModelText(dir / "in", m);
  WriteTextFileAtomic(dir / "ref.txt", [&](std::ostream& o) { o << ref.str(); });
  fs::create_directories(dir / "out");
  ColmapRun run{colmap, dir / "colmap.log"};
  if (RunColmap(run, "model_aligner",
                {"--input_path", (dir / "in").string(), "--output_path", (dir / "out").string(),
                 "--ref_images_path", (dir / "ref.txt").string(), "--ref_is_gps", "0",
                 "--alignment_type", "custom", "--robust_alignment", "1",
                 "--robust_alignment_max_error", FormatDouble(max_error)},
                message) != 0) {
    return std::nullopt;
  }
  if (!fs::exists(dir / "out" / "cameras.bin") && !fs::exists(dir / "out" / "cameras.txt")) {
    *message = "model_aligner found no alignment (" + std::to_string(refs) + " geotagged cameras)";
    return std::nullopt;
  }
  const ColmapModel aligned = ReadColmapModelAnyFormat(run, dir / "out");
  const ColmapImage* q = aligned.FindImage(rec.at("name"));
  if (!q) {
    *message = "model_aligner dropped the query";
    return std::nullopt;
  }
  return q->cam_from_world;
}

// vloc's registration of a local model to the geotags of its database cameras (thesis
// Sec. 3.4.3): LO-RANSAC over camera centres, 5DoF with gravity from the cameras of known
// orientation (7DoF when none is known, noted in `detail`). The query's pose in the
// world frame, or nullopt with `why` set.
std::optional<Rigid3d> RegisterToGeotags(const nlohmann::json& rec,
                                         const std::map<std::string, Geotag>& tags,
                                         const GeoRegisterOptions& registration,
                                         GravitySource gravity_source, nlohmann::json* detail,
                                         std::string* why) {
  std::vector<Eigen::Vector3d> src, dst;
  std::vector<Eigen::Quaterniond> cam_from_model, cam_from_world, all_cam_from_model;
  std::vector<Eigen::Quaterniond> accel_cam_from_model;
  std::vector<Eigen::Vector3d> accel_up;
  for (const nlohmann::json& cam : rec.at("database")) {
    const Rigid3d m = PoseFromJson(cam.at("cam_from_frame"));
    all_cam_from_model.push_back(m.rotation);
    auto t = tags.find(cam.at("image").get<std::string>());
    if (t != tags.end() && t->second.up) {
      accel_cam_from_model.push_back(m.rotation);
      accel_up.push_back(*t->second.up);
    }
    if (t == tags.end() || !t->second.position) continue;
    src.push_back(CameraCenter(m));
    dst.push_back(*t->second.position);
    if (!registration.use_altitude) dst.back().z() = 0;
    if (t->second.pose) {
      cam_from_model.push_back(m.rotation);
      cam_from_world.push_back(t->second.pose->rotation);
    }
  }
  GeoRegisterOptions ro = registration;
  Eigen::Vector3d gravity(0, 0, -1);
  if (ro.model == GeoModel::k5Dof) {
    const bool any = gravity_source == GravitySource::kAuto;
    if (!cam_from_model.empty() && (any || gravity_source == GravitySource::kKnown)) {
      gravity = MedianGravity(cam_from_model, cam_from_world);
      (*detail)["gravity_source"] = "database_orientations";
    } else if (!accel_up.empty() && (any || gravity_source == GravitySource::kAccelerometer)) {
      gravity = AccelerometerGravity(accel_cam_from_model, accel_up);
      (*detail)["gravity_source"] = "accelerometer";
      (*detail)["accelerometer_cameras"] = static_cast<int>(accel_up.size());
    } else if (any || gravity_source == GravitySource::kUpright) {
      all_cam_from_model.push_back(PoseFromJson(rec.at("query").at("cam_from_frame")).rotation);
      gravity = UprightGravity(all_cam_from_model);
      (*detail)["gravity_source"] = "upright_prior";
    } else {
      ro.model = GeoModel::k7Dof;  // the asked-for source has nothing here: no gravity
      (*detail)["note"] = gravity_source == GravitySource::kKnown
                              ? "no database orientation known: 7DoF instead of 5DoF "
                                "(--gravity known)"
                              : "no accelerometer record for the model's database images: "
                                "7DoF instead of 5DoF (--gravity accelerometer)";
    }
  }
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  if (ro.model == GeoModel::k4Dof) {
    if (cam_from_model.empty()) {
      *why = "4dof needs database cameras of known orientation (none in this model)";
      return std::nullopt;
    }
    rotation = MedianRotation(cam_from_model, cam_from_world);
    (*detail)["rotation_source"] = "database_orientations";
  }
  const GeoRegistration g = GeoRegister(src, dst, gravity, ro, rotation);
  (*detail)["registration"] = NameOf(GeoModelNames(), ro.model);
  (*detail)["geotagged_cameras"] = static_cast<int>(src.size());
  (*detail)["inliers"] = g.num_inliers;
  (*detail)["distinct_positions"] = g.distinct_positions;
  (*detail)["rms_residual_m"] = g.rms_residual_m;
  if (ro.model == GeoModel::k7Dof) (*detail)["spread_ratio"] = g.spread_ratio;
  if (g.ok) {
    (*detail)["scale"] = g.world_from_model.scale;
    return TransformPose(g.world_from_model, PoseFromJson(rec.at("query").at("cam_from_frame")));
  }
  *why = g.message;
  return std::nullopt;
}

}  // namespace

const NameTable<GravitySource>& GravitySourceNames() {
  static const NameTable<GravitySource> table = {{"auto", GravitySource::kAuto},
                                                 {"known", GravitySource::kKnown},
                                                 {"accelerometer", GravitySource::kAccelerometer},
                                                 {"upright", GravitySource::kUpright}};
  return table;
}

const NameTable<GeoEngine>& GeoEngineNames() {
  static const NameTable<GeoEngine> table = {{"vloc", GeoEngine::kVloc},
                                             {"colmap", GeoEngine::kColmap}};
  return table;
}

void GeoRegisterStageOptions::Check() const {
  CheckOption(!models.empty() && !dataset.empty() && !output.empty(),
              "--models, --dataset and --output are required");
  CheckOption(max_jump_m >= 0, "--max-jump-m must be >= 0");
  registration.Check();
}

void AddGeoRegisterOptions(CLI::App& app, GeoRegisterStageOptions* o) {
  app.add_option("--models", o->models, "local models (vloc-local-reconstruct)")->required();
  app.add_option("--dataset", o->dataset, "dataset root (geotags)")->required();
  AddDatasetPartOptions(app, &o->parts);
  app.add_option("--fallback-poses", o->fallback_poses, "poses for unregistered queries (SR/NN)");
  app.add_option("--fallback-label", o->fallback_label, "name of the fallback in the details")
      ->capture_default_str();
  app.add_option("--output,-o", o->output, "poses")->required();
  app.add_option("--details", o->details, "per-query details (default <stem>.details.jsonl)");
  AddNamedOption(app, "--engine", &o->engine, GeoEngineNames(),
                 "vloc's LO-RANSAC, or COLMAP's model_aligner");
  AddNamedOption(app, "--model", &o->registration.model, GeoModelNames(),
                 "gravity known (yaw, scale, translation), a full similarity, or the rotation "
                 "known from the database orientations (scale, translation)");
  AddNamedOption(app, "--gravity", &o->gravity, GravitySourceNames(),
                 "5dof: gravity from known database orientations, else from accelerometer "
                 "records, else the upright prior (auto), or one of them alone");
  app.add_option("--threshold-m", o->registration.threshold_m, "LO-RANSAC inlier threshold, m")
      ->capture_default_str();
  app.add_option("--max-iterations", o->registration.max_iterations, "LO-RANSAC iterations")
      ->capture_default_str();
  app.add_option("--max-jump-m", o->max_jump_m, "refuse poses this far from the fallback (0 = off)")
      ->capture_default_str();
  app.add_option("--min-positions", o->registration.min_distinct_positions,
                 "distinct geotag positions the inliers must span")
      ->capture_default_str();
  app.add_option("--min-spread-ratio", o->registration.min_spread_ratio,
                 "7dof: the inliers' spread across their line relative to along it; below, "
                 "refused as collinear (0 = never)")
      ->capture_default_str();
  app.add_flag("!--no-altitude", o->registration.use_altitude,
               "altitude unknown: register in the ground plane");
  app.add_flag("!--no-refine", o->registration.refine, "skip the Ceres refinement");
  app.add_option("--seed", o->registration.seed, "random seed")->capture_default_str();
  app.add_option("--colmap", o->colmap, "the colmap executable (--engine colmap)")
      ->capture_default_str();
}

int RunGeoRegister(GeoRegisterStageOptions options, const nlohmann::json& resolved_options) {
  if (options.details.empty())
    options.details =
        options.output.parent_path() / (options.output.stem().string() + ".details.jsonl");
  Provenance provenance("vloc-geo-register", resolved_options);
  if (options.engine == GeoEngine::kColmap) {
    CheckColmap(options.colmap);
    RemoveStaleWorkspaces(fs::temp_directory_path(), "geo");
  }
  const KaptureDataset dataset = ReadKaptureDataset(options.dataset, options.parts);
  std::map<std::string, Geotag> tags;
  int accel_rejected = 0;
  const std::map<std::string, Eigen::Vector3d> up =
      dataset.mapping.UpInCameraByImage(&accel_rejected);
  if (!dataset.mapping.records_accelerometer.empty()) {
    VLOC_LOG(Info) << "accelerometer: up directions for " << up.size() << " database images"
                   << (accel_rejected ? " (" + std::to_string(accel_rejected) +
                                            " readings not within 20% of g left out)"
                                      : std::string());
  }
  for (const KaptureRecord& r : dataset.mapping.records_camera) {
    Geotag t;
    if (auto u = up.find(r.path); u != up.end()) t.up = u->second;
    t.pose = dataset.mapping.SensorFromWorld(r.timestamp, r.device_id);
    if (auto p = PositionOfImage(dataset.mapping, r, dataset.geo_origin)) t.position = p->local;
    tags[r.path] = t;
  }
  std::map<std::string, Rigid3d> fallback;
  if (!options.fallback_poses.empty())
    for (const NamedPose& p : ReadPoses(options.fallback_poses))
      fallback[p.name] = p.cam_from_world;
  const std::vector<nlohmann::json> models = ReadJsonLines(options.models, kLocalModelsFormat);

  std::vector<NamedPose> poses;
  std::vector<nlohmann::json> details;
  std::map<std::string, int> sources;
  for (size_t index = 0; index < models.size(); ++index) try {
      const nlohmann::json& rec = models[index];
      const std::string name = rec.at("name");
      nlohmann::json detail = {{"name", name}, {"model_status", rec.at("status")}};
      std::optional<Rigid3d> pose;
      std::string why;
      if (rec.at("status") != "registered") {
        why = rec.value("message", rec.at("status").get<std::string>());
      } else if (rec.at("frame") == "world") {
        pose = PoseFromJson(rec.at("query").at("cam_from_frame"));
        detail["registration"] = "known database poses (world frame)";
      } else if (options.engine == GeoEngine::kColmap) {
        pose = AlignWithColmap(options.colmap, rec, tags, options.registration.threshold_m, &why);
        detail["registration"] = "colmap model_aligner";
      } else {
        pose = RegisterToGeotags(rec, tags, options.registration, options.gravity, &detail, &why);
      }
      if (pose && options.max_jump_m > 0) {
        if (auto f = fallback.find(name); f != fallback.end()) {
          const double jump = PositionError(f->second, *pose);
          detail["distance_from_fallback_m"] = jump;
          if (jump > options.max_jump_m) {
            pose.reset();
            why = "registered pose " + FormatDouble(jump) +
                  " m from the fallback pose (> --max-jump-m)";
          }
        }
      }
      if (pose) {
        detail["source"] = "local_model";
      } else if (auto f = fallback.find(name); f != fallback.end()) {
        pose = f->second;
        detail["source"] = "fallback_" + options.fallback_label;
        detail["reason"] = why;
      } else {
        detail["source"] = "none";
        detail["reason"] = why;
      }
      sources[detail["source"].get<std::string>()]++;
      if (pose) poses.push_back({name, *pose});
      details.push_back(std::move(detail));
    } catch (const std::exception& e) {  // a field missing or invalid: name the file and record
      throw FormatError(options.models.string(),
                        "record " + std::to_string(index + 1) + ": " + e.what());
    }
  // The details, then the poses (the make target), then their sidecar; poses whose sidecar
  // cannot be written (a full disk) are removed, so a rerun redoes them.
  JsonLinesWriter details_out(options.details, kQueryDetailsFormat, /*resume=*/false);
  for (const nlohmann::json& detail : details) details_out.Append(detail);
  details_out.Commit();
  WritePoses(options.output, poses);
  provenance.AddInput(options.models);
  if (!options.fallback_poses.empty()) provenance.AddInput(options.fallback_poses);
  provenance.AddOutput(options.output);
  provenance.AddOutput(options.details);
  provenance.SetCount("queries", static_cast<int64_t>(models.size()));
  for (const auto& [s, n] : sources) provenance.SetCount("pose_" + s, n);
  try {
    provenance.WriteFor(options.output);
  } catch (...) {
    std::error_code ec;
    std::filesystem::remove(options.output, ec);
    throw;
  }
  VLOC_LOG(Info) << models.size() << " queries: " << sources["local_model"]
                 << " from local models, " << sources["fallback_" + options.fallback_label]
                 << " fallback " << options.fallback_label << ", " << sources["none"]
                 << " without a pose";
  return kExitOk;
}

}  // namespace vloc
