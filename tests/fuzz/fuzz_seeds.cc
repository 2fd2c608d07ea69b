// Writes the seed corpora of the fuzz targets (valid artifacts as vloc writes them) so that no
// binary seed needs to live in the repository: vloc-fuzz-seeds OUT_DIR.
#include <fstream>
#include <iostream>
#include <string>

#include "common/io/features_h5.h"
#include "common/io/format.h"
#include "common/io/kapture.h"
#include "common/io/provenance.h"
#include "common/io/text_artifacts.h"
#include "common/util/atomic_file.h"

namespace fs = std::filesystem;
using namespace vloc;

namespace {

void Seed(const fs::path& dir, const std::string& name, const std::string& bytes) {
  fs::create_directories(dir);
  std::ofstream(dir / name, std::ios::binary) << bytes;
}

// A text artifact written by vloc's own writer, prefixed with the reader selector byte.
void TextSeed(const fs::path& dir, const std::string& name, char selector, const fs::path& file) {
  Seed(dir, name, std::string(1, selector) + ReadTextFile(file));
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: vloc-fuzz-seeds OUT_DIR\n";
    return 2;
  }
  const fs::path out = argv[1];
  const fs::path work = out / "work";
  fs::create_directories(work);
  const Rigid3d pose(Eigen::Quaterniond(0.9, 0.1, -0.2, 0.3), Eigen::Vector3d(1, -2, 3));

  // Text artifacts.
  WritePairs(work / "pairs.txt",
             {{"query/q0.jpg", "db/a.jpg", 0.9}, {"query/q0.jpg", "db/b.jpg", 0.5}});
  WritePoses(work / "poses.txt", {{"query/q0.jpg", pose}, {"query/q1.jpg", pose}});
  {
    JsonLinesWriter w(work / "models.jsonl", kLocalModelsFormat, false);
    w.Append({{"name", "query/q0.jpg"},
              {"status", "registered"},
              {"frame", "world"},
              {"query", {{"cam_from_frame", PoseToJson(pose)}}},
              {"database", {{{"image", "db/a.jpg"}, {"cam_from_frame", PoseToJson(pose)}}}}});
    w.Commit();
  }
  {
    JsonLinesWriter w(work / "candidates.jsonl", kPoseCandidatesFormat, false);
    w.Append({{"name", "query/q0.jpg"},
              {"status", "localized"},
              {"candidates",
               {{{"image", "db/a.jpg"}, {"inliers", 42}, {"cam_from_world", PoseToJson(pose)}}}}});
    w.Commit();
  }
  GeoOrigin origin;
  origin.zone = 10;
  origin.northern = true;
  origin.easting_m = 551130.77;
  origin.northing_m = 4180998.88;
  origin.altitude_m = 10;
  WriteGeoOrigin(work / "geo_origin.json", origin);
  WriteReferencePoints(work / "points.txt",
                       {{"query/q0.jpg",
                         {{Eigen::Vector2d(12.5, 12.5), Eigen::Vector3d(42.8, 64.0, 7.2)},
                          {Eigen::Vector2d(37.5, 12.5), Eigen::Vector3d(43.6, 64.0, 7.4)}}}});
  Provenance provenance("vloc-fuzz-seeds", {{"threads", "1"}});
  provenance.AddOutput(work / "poses.txt");
  provenance.WriteFor(work / "poses.txt");
  const fs::path text = out / "text_artifacts";
  TextSeed(text, "pairs", 0, work / "pairs.txt");
  TextSeed(text, "poses", 1, work / "poses.txt");
  TextSeed(text, "models", 2, work / "models.jsonl");
  TextSeed(text, "candidates", 3, work / "candidates.jsonl");
  TextSeed(text, "geo_origin", 4, work / "geo_origin.json");
  TextSeed(text, "provenance", 5, ProvenancePath(work / "poses.txt"));
  TextSeed(text, "reference_points", 6, work / "points.txt");

  // Kapture: the six files joined by "----" lines.
  Seed(out / "kapture", "rig",
       "# kapture format: 1.1\n"
       "cam0, phone, camera, SIMPLE_RADIAL, 320, 240, 280, 160, 120, 0.01\n"
       "pano, theta, camera, EQUIRECTANGULAR, 64, 32\n"
       "gps, gnss, gnss, EPSG:4326\n"
       "depth0, scanner, depth, PINHOLE, 320, 240, 280, 280, 160, 120\n"
       "\n----\n"
       "# kapture format: 1.1\nrig0, cam0, 1, 0, 0, 0, 0, 0, 0\n"
       "\n----\n"
       "# kapture format: 1.1\n0, rig0, 0.9, 0.1, -0.2, 0.3, 1, -2, 3\n"
       "1, cam0, 1, 0, 0, 0, 0.5, 0, 0\n"
       "\n----\n"
       "# kapture format: 1.1\n0, cam0, cam0/0000.jpg\n1, cam0, cam0/0001.jpg\n"
       "\n----\n"
       "# kapture format: 1.1\n0, gps, -122.4194, 37.7749, 10.0, 1.0, 5.0\n"
       "\n----\n"
       "# kapture format: 1.1\n0, depth0, depth0/0000.depth\n");

  // HDF5 artifacts as vloc writes them.
  const fs::path h5 = out / "features_h5";
  fs::create_directories(h5);
  {
    H5File f = OpenFeatureFile(h5 / "local.h5", kLocalFeaturesFormat, H5File::Mode::kCreate);
    LocalFeatures lf;
    lf.keypoints.resize(3, 2);
    lf.keypoints << 1, 2, 3, 4, 5, 6;
    lf.descriptors = DescriptorMatrix::Constant(8, 3, 0.25f);
    lf.scores = Eigen::VectorXf::Constant(3, 1.0f);
    lf.image_width = 64;
    lf.image_height = 48;
    WriteLocalFeatures(f, "db/a.jpg", lf);
    DescriptorVariation v;  // chunklet-sift: keypoint 1 is a chunklet of 3 with rank 2
    v.sizes = Eigen::Vector3i(1, 3, 1);
    v.offsets = Eigen::Vector4i(0, 0, 2, 2);
    v.basis = DescriptorMatrix::Identity(8, 2);
    v.eigenvalues = Eigen::Vector2f(0.5f, 0.25f);
    WriteDescriptorVariation(f, "db/a.jpg", v);
    WriteLocalFeatures(f, "query/q0.jpg", lf);
  }
  {
    H5File f = OpenFeatureFile(h5 / "global.h5", kGlobalFeaturesFormat, H5File::Mode::kCreate);
    WriteGlobalDescriptor(f, "db/a.jpg", Eigen::VectorXf::Constant(16, 0.25f));
  }
  {
    H5File f = OpenFeatureFile(h5 / "matches.h5", kMatchesFormat, H5File::Mode::kCreate);
    Matches m;
    m.matches0 = {0, -1, 2};
    m.matching_scores0 = {0.9f, 0.f, 0.5f};
    WriteMatches(f, "query/q0.jpg", "db/a.jpg", m);
  }

  // Presets.
  Seed(out / "preset", "preset.toml",
       "# a preset\ncount = 7\nratio = 0.8\nname = \"x\"\nthresholds = [0.25, 0.5, 1]\n"
       "flag = true\nshard = \"1/4\"\n");
  fs::remove_all(work);
  return 0;
}
