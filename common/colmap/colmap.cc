#include "common/colmap/colmap.h"

#include <csignal>
#include <spawn.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <fcntl.h>

#include <cctype>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <iomanip>
#include <sstream>

#include "common/util/atomic_file.h"
#include "common/util/error.h"
#include "common/util/text.h"

extern char** environ;

namespace vloc {

namespace fs = std::filesystem;

int64_t ColmapPairId(int image_id1, int image_id2) {
  if (image_id1 > image_id2) std::swap(image_id1, image_id2);
  return static_cast<int64_t>(image_id1) * 2147483647 + image_id2;
}

// ---------------------------------------------------------------------------------------------
// Database

namespace {

// COLMAP 3.8's schema (src/base/database.cc, CreateTables), verbatim in substance.
const char* kSchema = R"SQL(
CREATE TABLE IF NOT EXISTS cameras (camera_id INTEGER PRIMARY KEY AUTOINCREMENT NOT NULL,
  model INTEGER NOT NULL, width INTEGER NOT NULL, height INTEGER NOT NULL, params BLOB,
  prior_focal_length INTEGER NOT NULL);
CREATE TABLE IF NOT EXISTS images (image_id INTEGER PRIMARY KEY AUTOINCREMENT NOT NULL,
  name TEXT NOT NULL UNIQUE, camera_id INTEGER NOT NULL, prior_qw REAL, prior_qx REAL,
  prior_qy REAL, prior_qz REAL, prior_tx REAL, prior_ty REAL, prior_tz REAL,
  CONSTRAINT image_id_check CHECK(image_id >= 0 and image_id < 2147483647),
  FOREIGN KEY(camera_id) REFERENCES cameras(camera_id));
CREATE UNIQUE INDEX IF NOT EXISTS index_name ON images(name);
CREATE TABLE IF NOT EXISTS keypoints (image_id INTEGER PRIMARY KEY NOT NULL,
  rows INTEGER NOT NULL, cols INTEGER NOT NULL, data BLOB,
  FOREIGN KEY(image_id) REFERENCES images(image_id) ON DELETE CASCADE);
CREATE TABLE IF NOT EXISTS descriptors (image_id INTEGER PRIMARY KEY NOT NULL,
  rows INTEGER NOT NULL, cols INTEGER NOT NULL, data BLOB,
  FOREIGN KEY(image_id) REFERENCES images(image_id) ON DELETE CASCADE);
CREATE TABLE IF NOT EXISTS matches (pair_id INTEGER PRIMARY KEY NOT NULL,
  rows INTEGER NOT NULL, cols INTEGER NOT NULL, data BLOB);
CREATE TABLE IF NOT EXISTS two_view_geometries (pair_id INTEGER PRIMARY KEY NOT NULL,
  rows INTEGER NOT NULL, cols INTEGER NOT NULL, data BLOB, config INTEGER NOT NULL,
  F BLOB, E BLOB, H BLOB, qvec BLOB, tvec BLOB);
)SQL";

class Statement {
 public:
  Statement(sqlite3* db, const std::string& sql, const std::string& path) : path_(path) {
    if (sqlite3_prepare_v2(db, sql.c_str(), -1, &stmt_, nullptr) != SQLITE_OK)
      throw Error(path + ": SQLite: " + sqlite3_errmsg(db));
  }
  ~Statement() { sqlite3_finalize(stmt_); }
  void Int(int i, int64_t v) { sqlite3_bind_int64(stmt_, i, v); }
  void Double(int i, double v) { sqlite3_bind_double(stmt_, i, v); }
  void Null(int i) { sqlite3_bind_null(stmt_, i); }
  void Text(int i, const std::string& v) {
    sqlite3_bind_text(stmt_, i, v.c_str(), -1, SQLITE_TRANSIENT);
  }
  void Blob(int i, const void* data, size_t bytes) {
    sqlite3_bind_blob(stmt_, i, data, static_cast<int>(bytes), SQLITE_TRANSIENT);
  }
  void Run() {
    if (sqlite3_step(stmt_) != SQLITE_DONE)
      throw Error(path_ + ": SQLite: " + sqlite3_errmsg(sqlite3_db_handle(stmt_)));
  }

 private:
  sqlite3_stmt* stmt_ = nullptr;
  std::string path_;
};

}  // namespace

struct ColmapDatabase::Impl {
  sqlite3* db = nullptr;
};

ColmapDatabase::ColmapDatabase(const fs::path& path) : db_(new Impl), path_(path.string()) {
  if (fs::exists(path))
    throw Error(path_ + ": exists already (a COLMAP database is written fresh)");
  if (sqlite3_open(path_.c_str(), &db_->db) != SQLITE_OK) {
    const std::string why = db_->db ? sqlite3_errmsg(db_->db) : "out of memory";
    sqlite3_close(db_->db);
    delete db_;
    throw Error(path_ + ": cannot create the COLMAP database: " + why);
  }
  Exec(kSchema);
}

ColmapDatabase::~ColmapDatabase() {
  sqlite3_close(db_->db);
  delete db_;
}

void ColmapDatabase::Exec(const std::string& sql) {
  char* err = nullptr;
  if (sqlite3_exec(db_->db, sql.c_str(), nullptr, nullptr, &err) != SQLITE_OK) {
    const std::string why = err ? err : "?";
    sqlite3_free(err);
    throw Error(path_ + ": SQLite: " + why);
  }
}

void ColmapDatabase::Begin() { Exec("BEGIN TRANSACTION;"); }
void ColmapDatabase::Commit() { Exec("COMMIT;"); }

int ColmapDatabase::AddCamera(const Camera& camera, bool prior_focal_length) {
  Statement s(db_->db,
              "INSERT INTO cameras(model, width, height, params, prior_focal_length) "
              "VALUES(?, ?, ?, ?, ?);",
              path_);
  s.Int(1, static_cast<int>(camera.model));
  s.Int(2, camera.width);
  s.Int(3, camera.height);
  s.Blob(4, camera.params.data(), camera.params.size() * sizeof(double));
  s.Int(5, prior_focal_length ? 1 : 0);
  s.Run();
  return static_cast<int>(sqlite3_last_insert_rowid(db_->db));
}

int ColmapDatabase::AddImage(const std::string& name, int camera_id,
                             const std::optional<Rigid3d>& prior) {
  Statement s(db_->db,
              "INSERT INTO images(name, camera_id, prior_qw, prior_qx, prior_qy, prior_qz, "
              "prior_tx, prior_ty, prior_tz) VALUES(?, ?, ?, ?, ?, ?, ?, ?, ?);",
              path_);
  s.Text(1, name);
  s.Int(2, camera_id);
  if (prior) {
    const Eigen::Quaterniond& q = prior->rotation;
    const double v[7] = {q.w(),
                         q.x(),
                         q.y(),
                         q.z(),
                         prior->translation.x(),
                         prior->translation.y(),
                         prior->translation.z()};
    for (int i = 0; i < 7; ++i) s.Double(3 + i, v[i]);
  } else {
    for (int i = 0; i < 7; ++i) s.Null(3 + i);
  }
  s.Run();
  return static_cast<int>(sqlite3_last_insert_rowid(db_->db));
}

void ColmapDatabase::AddKeypoints(int image_id, const LocalFeatures& f) {
  const bool shape = f.scales.size() == f.size() && f.orientations.size() == f.size();
  const int cols = shape ? 4 : 2;
  std::vector<float> data(static_cast<size_t>(f.size()) * cols);
  for (int i = 0; i < f.size(); ++i) {
    data[i * cols] = f.keypoints(i, 0) + 0.5f;  // hloc -> COLMAP pixel convention
    data[i * cols + 1] = f.keypoints(i, 1) + 0.5f;
    if (shape) {
      data[i * cols + 2] = f.scales(i);
      data[i * cols + 3] = f.orientations(i);
    }
  }
  Statement s(db_->db, "INSERT INTO keypoints(image_id, rows, cols, data) VALUES(?, ?, ?, ?);",
              path_);
  s.Int(1, image_id);
  s.Int(2, f.size());
  s.Int(3, cols);
  s.Blob(4, data.data(), data.size() * sizeof(float));
  s.Run();
}

void ColmapDatabase::AddMatches(int image_id1, int image_id2, const std::vector<int32_t>& matches0,
                                bool verified, TwoViewConfig config) {
  const bool swap = image_id1 > image_id2;
  std::vector<uint32_t> rows;
  for (size_t i = 0; i < matches0.size(); ++i) {
    if (matches0[i] < 0) continue;
    const uint32_t a = static_cast<uint32_t>(i), b = static_cast<uint32_t>(matches0[i]);
    rows.push_back(swap ? b : a);
    rows.push_back(swap ? a : b);
  }
  const int64_t pair = ColmapPairId(image_id1, image_id2);
  const int64_t n = static_cast<int64_t>(rows.size() / 2);
  {
    Statement s(db_->db, "INSERT INTO matches(pair_id, rows, cols, data) VALUES(?, ?, 2, ?);",
                path_);
    s.Int(1, pair);
    s.Int(2, n);
    s.Blob(3, rows.data(), rows.size() * sizeof(uint32_t));
    s.Run();
  }
  if (verified) {
    Statement s(db_->db,
                "INSERT INTO two_view_geometries(pair_id, rows, cols, data, config) "
                "VALUES(?, ?, 2, ?, ?);",
                path_);
    s.Int(1, pair);
    s.Int(2, n);
    s.Blob(3, rows.data(), rows.size() * sizeof(uint32_t));
    s.Int(4, static_cast<int>(config));
    s.Run();
  }
}

// ---------------------------------------------------------------------------------------------
// Models

const ColmapImage* ColmapModel::FindImage(const std::string& name) const {
  for (const auto& [id, image] : images)
    if (image.name == name) return &image;
  return nullptr;
}

double ColmapModel::MeanReprojectionError(const ColmapImage& image, int* observations) const {
  const auto cam = cameras.find(image.camera_id);
  double sum = 0;
  int n = 0;
  for (size_t i = 0; i < image.point3d_ids.size(); ++i) {
    auto p = points.find(image.point3d_ids[i]);
    if (p == points.end() || cam == cameras.end()) continue;
    const auto px = cam->second.Project(image.cam_from_world * p->second.xyz);
    if (!px) continue;
    sum += (*px - image.points2d[i]).norm();
    ++n;
  }
  if (observations) *observations = n;
  return n ? sum / n : NAN;
}

namespace {

std::vector<std::string> Tokens(const std::string& line) {
  std::istringstream s(line);
  std::vector<std::string> out;
  std::string t;
  while (s >> t) out.push_back(t);
  return out;
}

double ParseNumber(const std::string& s, LineReader& r) {
  try {
    size_t used = 0;
    const double v = std::stod(s, &used);
    if (used == s.size()) return v;
  } catch (const std::exception&) {
  }
  r.Fail("not a number: '" + s + "'");
  return 0;
}

}  // namespace

ColmapModel ReadColmapModelText(const fs::path& dir) {
  ColmapModel m;
  {
    LineReader r(dir / "cameras.txt");
    std::string line;
    while (r.Next(&line)) {
      if (Trim(line).empty() || line[0] == '#') continue;
      const auto t = Tokens(line);
      if (t.size() < 5) r.Fail("camera line needs ID MODEL WIDTH HEIGHT PARAMS");
      std::vector<double> params;
      for (size_t i = 4; i < t.size(); ++i) params.push_back(ParseNumber(t[i], r));
      try {
        m.cameras[std::stoi(t[0])] =
            Camera::Create(CameraModelFromName(t[1]), std::stoi(t[2]), std::stoi(t[3]), params);
      } catch (const std::exception& e) {
        r.Fail(e.what());
      }
    }
  }
  {
    LineReader r(dir / "images.txt");
    std::string line;
    bool header = true;
    ColmapImage current;
    while (r.Next(&line)) {
      if (line.size() && line[0] == '#') continue;
      if (header) {
        if (Trim(line).empty()) continue;
        const auto t = Tokens(line);
        if (t.size() != 10) r.Fail("image line needs ID QW QX QY QZ TX TY TZ CAMERA_ID NAME");
        current = ColmapImage();
        current.image_id = std::stoi(t[0]);
        current.cam_from_world = Rigid3d(
            Eigen::Quaterniond(ParseNumber(t[1], r), ParseNumber(t[2], r), ParseNumber(t[3], r),
                               ParseNumber(t[4], r)),
            Eigen::Vector3d(ParseNumber(t[5], r), ParseNumber(t[6], r), ParseNumber(t[7], r)));
        current.camera_id = std::stoi(t[8]);
        current.name = t[9];
        header = false;
      } else {
        const auto t = Tokens(line);
        if (t.size() % 3) r.Fail("points line needs X Y POINT3D_ID triples");
        for (size_t i = 0; i + 2 < t.size(); i += 3) {
          current.points2d.emplace_back(ParseNumber(t[i], r), ParseNumber(t[i + 1], r));
          current.point3d_ids.push_back(std::stoll(t[i + 2]));
        }
        m.images[current.image_id] = current;
        header = true;
      }
    }
    if (!header) m.images[current.image_id] = current;  // last image without a points line
  }
  {
    LineReader r(dir / "points3D.txt");
    std::string line;
    while (r.Next(&line)) {
      if (Trim(line).empty() || line[0] == '#') continue;
      const auto t = Tokens(line);
      if (t.size() < 8) r.Fail("point line needs ID X Y Z R G B ERROR TRACK[]");
      ColmapPoint p;
      p.xyz = {ParseNumber(t[1], r), ParseNumber(t[2], r), ParseNumber(t[3], r)};
      p.error = ParseNumber(t[7], r);
      p.track_length = static_cast<int>((t.size() - 8) / 2);
      m.points[std::stoll(t[0])] = p;
    }
  }
  return m;
}

void WriteColmapModelText(const fs::path& dir, const ColmapModel& m) {
  fs::create_directories(dir);
  WriteTextFileAtomic(dir / "cameras.txt", [&](std::ostream& out) {
    out << "# Camera list with one line of data per camera:\n"
        << "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n";
    out << std::setprecision(17);
    for (const auto& [id, c] : m.cameras) {
      out << id << " " << c.ModelName() << " " << c.width << " " << c.height;
      for (double p : c.params) out << " " << p;
      out << "\n";
    }
  });
  WriteTextFileAtomic(dir / "images.txt", [&](std::ostream& out) {
    out << "# Image list with two lines of data per image:\n"
        << "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
        << "#   POINTS2D[] as (X, Y, POINT3D_ID)\n";
    out << std::setprecision(17);
    for (const auto& [id, im] : m.images) {
      const auto& q = im.cam_from_world.rotation;
      const auto& t = im.cam_from_world.translation;
      out << id << " " << q.w() << " " << q.x() << " " << q.y() << " " << q.z() << " " << t.x()
          << " " << t.y() << " " << t.z() << " " << im.camera_id << " " << im.name << "\n";
      for (size_t i = 0; i < im.points2d.size(); ++i)
        out << (i ? " " : "") << im.points2d[i].x() << " " << im.points2d[i].y() << " "
            << im.point3d_ids[i];
      out << "\n";
    }
  });
  WriteTextFileAtomic(dir / "points3D.txt", [&](std::ostream& out) {
    out << "# 3D point list with one line of data per point:\n"
        << "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n";
    out << std::setprecision(17);
    for (const auto& [id, p] : m.points)
      out << id << " " << p.xyz.x() << " " << p.xyz.y() << " " << p.xyz.z() << " 128 128 128 "
          << p.error << "\n";
  });
}

// ---------------------------------------------------------------------------------------------
// Running colmap

namespace {

// The line that says why: COLMAP's last fatal glog line ("F20261213 ... Check failed: ...")
// or "ERROR: ..." line, else its last non-empty line (a crash ends with a stack trace).
std::string ColmapFailureReason(const fs::path& log) {
  std::ifstream in(log);
  std::string line, last, reason;
  while (std::getline(in, line)) {
    const std::string t = Trim(line);
    if (t.empty()) continue;
    last = t;
    const bool fatal =
        t.size() > 9 && t[0] == 'F' && std::isdigit(static_cast<unsigned char>(t[1]));
    if (fatal || StartsWith(t, "ERROR")) reason = t;
  }
  if (!reason.empty()) {
    if (reason[0] != 'F') return reason;
    // Drop glog's "F20261213 10:46:50.407181 31930 " prefix (date, time, thread id; the id is
    // padded with spaces), so that the message does not depend on the run.
    std::istringstream fields(reason);
    std::string date, time, thread, rest;
    fields >> date >> time >> thread;
    std::getline(fields, rest);
    return rest.empty() ? reason : Trim(rest);
  }
  return last.empty() ? "(no output)" : last;
}

int Spawn(const std::vector<std::string>& argv, const fs::path& log, bool* not_found) {
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  const std::string log_path = log.empty() ? "/dev/null" : log.string();
  posix_spawn_file_actions_addopen(&actions, 1, log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND,
                                   0644);
  posix_spawn_file_actions_adddup2(&actions, 1, 2);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  // glog (COLMAP's and Ceres's logger) writes log files into $TMPDIR that nobody removes, two
  // per run: put them beside our log, in the workspace, which is removed with it.
  std::vector<std::string> env_strings;
  if (!log.empty()) env_strings.push_back("GLOG_log_dir=" + log.parent_path().string());
  for (char** e = environ; *e != nullptr; ++e) {
    if (log.empty() || !StartsWith(*e, "GLOG_log_dir=")) env_strings.push_back(*e);
  }
  std::vector<char*> env;
  for (std::string& e : env_strings) env.push_back(e.data());
  env.push_back(nullptr);
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, args[0], &actions, nullptr, args.data(), env.data());
  posix_spawn_file_actions_destroy(&actions);
  *not_found = false;
  if (rc != 0) {
    *not_found = true;
    return -1;
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) return -1;
  }
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
  return -1;
}

}  // namespace

void CheckColmap(const fs::path& executable) {
  bool not_found = false;
  const int rc = Spawn({executable.string(), "help"}, "", &not_found);
  if (not_found) {
    throw Error("cannot run '" + executable.string() +
                "': COLMAP not found (apt-get install colmap, or pass --colmap PATH)");
  }
  if (rc != 0) {
    throw Error("'" + executable.string() + " help' exited " + std::to_string(rc) +
                ": is this COLMAP?");
  }
}

int RunColmap(const ColmapRun& run, const std::string& subcommand,
              const std::vector<std::string>& args, std::string* message) {
  std::vector<std::string> argv = {run.executable.string(), subcommand};
  argv.insert(argv.end(), args.begin(), args.end());
  if (!run.log.empty()) {
    std::ofstream(run.log, std::ios::app) << "\n$";
    for (const std::string& a : argv) std::ofstream(run.log, std::ios::app) << " " << a;
    std::ofstream(run.log, std::ios::app) << "\n";
  }
  bool not_found = false;
  const int rc = Spawn(argv, run.log, &not_found);
  if (not_found) {
    throw Error("cannot run '" + run.executable.string() +
                "': COLMAP not found (apt-get install colmap, or pass --colmap PATH)");
  }
  // Killed from outside (the job stopped: Slurm's SIGTERM, Ctrl-C, a kill -9 or the OOM killer):
  // not an outcome of this problem, so not something to record as one.
  if (rc == 128 + SIGTERM || rc == 128 + SIGINT || rc == 128 + SIGKILL || rc == 128 + SIGHUP) {
    throw Error("colmap " + subcommand + " was killed by signal " + std::to_string(rc - 128) +
                " (the job was stopped, or memory ran out); nothing is recorded for this "
                "problem and a rerun resumes here");
  }
  if (rc != 0 && message) {
    *message = "colmap " + subcommand + " exited " + std::to_string(rc) + ": " +
               (run.log.empty() ? std::string("(no log)") : ColmapFailureReason(run.log));
  }
  return rc;
}

ColmapModel ReadColmapModelAnyFormat(const ColmapRun& run, const fs::path& dir) {
  if (fs::exists(dir / "cameras.txt")) return ReadColmapModelText(dir);
  if (!fs::exists(dir / "cameras.bin")) throw Error(dir.string() + ": no COLMAP model here");
  const fs::path text = dir.string() + "_txt";
  fs::create_directories(text);
  std::string message;
  if (RunColmap(
          run, "model_converter",
          {"--input_path", dir.string(), "--output_path", text.string(), "--output_type", "TXT"},
          &message) != 0) {
    throw Error(message);
  }
  return ReadColmapModelText(text);
}

}  // namespace vloc
