#include <random>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "common/matching/matcher.h"
#include "common/matching/verify.h"
#include "common/util/error.h"

namespace vloc {
namespace {

// Unit-norm, non-negative random descriptors (like RootSIFT), D x N.
DescriptorMatrix RandomDescriptors(int n, std::mt19937* rng, int dims = 128) {
  std::uniform_real_distribution<float> u(0, 1);
  DescriptorMatrix d(dims, n);
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < dims; ++i) d(i, j) = u(*rng) * u(*rng);
    d.col(j).normalize();
  }
  return d;
}

DescriptorMatrix Perturbed(const DescriptorMatrix& d, float sigma, std::mt19937* rng) {
  std::normal_distribution<float> noise(0, sigma);
  DescriptorMatrix out = d;
  for (Eigen::Index j = 0; j < d.cols(); ++j) {
    for (Eigen::Index i = 0; i < d.rows(); ++i) out(i, j) = std::max(0.0f, d(i, j) + noise(*rng));
    out.col(j).normalize();
  }
  return out;
}

// Image 0: `inliers` points related to image 1 by a homography, then `outliers` keypoints that
// exist in image 0 only, with their own descriptors. Image 1 lists its points shuffled.
struct PlantedPair {
  LocalFeatures image0, image1;
  std::vector<int> truth;  // for each keypoint of image 0: its keypoint in image 1 or -1
};

PlantedPair MakeHomographyPair(int inliers, int outliers, std::mt19937* rng) {
  Eigen::Matrix3d h;
  h << 0.9, 0.08, 30, -0.05, 1.1, -12, 2e-4, -1e-4, 1;
  std::uniform_real_distribution<double> ux(20, 620), uy(20, 460);
  PlantedPair p;
  const int n0 = inliers + outliers;
  p.image0.keypoints.resize(n0, 2);
  p.image0.descriptors = RandomDescriptors(n0, rng);
  std::vector<int> order(inliers);
  for (int i = 0; i < inliers; ++i) order[i] = i;
  std::shuffle(order.begin(), order.end(), *rng);
  p.image1.keypoints.resize(inliers + outliers, 2);
  p.image1.descriptors = RandomDescriptors(inliers + outliers, rng);  // outliers: unrelated
  const DescriptorMatrix noisy = Perturbed(p.image0.descriptors, 0.01f, rng);
  p.truth.assign(n0, -1);
  for (int i = 0; i < n0; ++i) {
    const Eigen::Vector3d x(ux(*rng), uy(*rng), 1);
    p.image0.keypoints.row(i) = x.head<2>().cast<float>().transpose();
    if (i >= inliers) continue;
    const Eigen::Vector3d y = h * x;
    const int j = order[i];
    p.image1.keypoints.row(j) = (y.head<2>() / y.z()).cast<float>().transpose();
    p.image1.descriptors.col(j) = noisy.col(i);
    p.truth[i] = j;
  }
  for (int j = inliers; j < inliers + outliers; ++j)
    p.image1.keypoints.row(j) << static_cast<float>(ux(*rng)), static_cast<float>(uy(*rng));
  return p;
}

TEST(Matcher, FindsPlantedCorrespondencesExactAndIndexed) {
  std::mt19937 rng(3);
  const PlantedPair p = MakeHomographyPair(300, 200, &rng);
  for (const char* index : {"exact", "kmeans", "kdtree"}) {
    MatchOptions options;
    const bool exact = std::string(index) == "exact";
    options.exact = exact;
    if (!exact) options.index = index;
    const QueryMatcher matcher(p.image0.descriptors, options);
    const Matches m = matcher.Match(p.image1.descriptors);
    int correct = 0, wrong = 0;
    for (size_t i = 0; i < m.matches0.size(); ++i) {
      if (m.matches0[i] < 0) continue;
      (m.matches0[i] == p.truth[i] ? correct : wrong)++;
    }
    EXPECT_GE(correct, exact ? 300 : 290) << index;
    EXPECT_LE(wrong, 5) << index;
    for (size_t i = 0; i < m.matches0.size(); ++i) {
      if (m.matches0[i] >= 0) {
        EXPECT_GT(m.matching_scores0[i], 0.9f);  // near-duplicates: cosine close to 1
      }
    }
  }
}

TEST(Matcher, RatioTestRejectsAmbiguousMatchesAndCanBeDisabled) {
  std::mt19937 rng(5);
  DescriptorMatrix query = RandomDescriptors(2, &rng);
  // Two query descriptors almost equal: a database descriptor near both is ambiguous.
  query.col(1) = Perturbed(query.col(0), 0.002f, &rng);
  const DescriptorMatrix db = Perturbed(query.col(0), 0.01f, &rng);
  MatchOptions options;
  options.exact = true;
  EXPECT_EQ(QueryMatcher(query, options).Match(db).NumMatches(), 0);
  options.ratio = 0;  // disabled (indoor setting of thesis Sec. 4.5.3)
  EXPECT_EQ(QueryMatcher(query, options).Match(db).NumMatches(), 1);
}

TEST(Matcher, MutualCheckAndOneToOne) {
  std::mt19937 rng(7);
  const DescriptorMatrix query = RandomDescriptors(50, &rng);
  // Database: a copy of query keypoint 0 twice (both pick query 0; one-to-one keeps one).
  DescriptorMatrix db(128, 2);
  db.col(0) = Perturbed(query.col(0), 0.01f, &rng);
  db.col(1) = Perturbed(query.col(0), 0.02f, &rng);
  MatchOptions options;
  options.exact = true;
  options.ratio = 0;
  const Matches m = QueryMatcher(query, options).Match(db);
  EXPECT_EQ(m.NumMatches(), 1);
  EXPECT_GE(m.matches0[0], 0);
  for (bool exact : {true, false}) {
    options.mutual = true;
    options.exact = exact;
    const Matches mm = QueryMatcher(query, options).Match(db);
    EXPECT_EQ(mm.NumMatches(), 1);
    EXPECT_EQ(mm.matches0[0], m.matches0[0]);
  }
}

TEST(Matcher, KMeansIndexIsReproducible) {
  std::mt19937 rng(4);
  const PlantedPair p = MakeHomographyPair(400, 400, &rng);
  const MatchOptions options;
  const Matches a = QueryMatcher(p.image0.descriptors, options).Match(p.image1.descriptors);
  std::srand(12345);  // whatever else drew from std::rand() before
  const Matches b = QueryMatcher(p.image0.descriptors, options).Match(p.image1.descriptors);
  EXPECT_EQ(a.matches0, b.matches0);
}

TEST(Matcher, EmptyInputsAndDimensionMismatch) {
  std::mt19937 rng(9);
  const DescriptorMatrix some = RandomDescriptors(10, &rng);
  const MatchOptions options;
  EXPECT_EQ(QueryMatcher(DescriptorMatrix(128, 0), options).Match(some).NumMatches(), 0);
  EXPECT_EQ(QueryMatcher(some, options).Match(DescriptorMatrix(128, 0)).NumMatches(), 0);
  EXPECT_EQ(QueryMatcher(some.leftCols(1), options).Match(some).NumMatches(), 1);
  EXPECT_THROW(QueryMatcher(some, options).Match(RandomDescriptors(3, &rng, 64)), Error);
}

TEST(Verify, PlantedHomographyRecoversAllTrueMatches) {
  std::mt19937 rng(11);
  const PlantedPair p = MakeHomographyPair(200, 0, &rng);
  // Tentative matches: the 200 true ones plus 100 wrong ones.
  Matches tentative;
  tentative.matches0 = p.truth;
  LocalFeatures q = p.image0;
  const int wrong = 100;
  q.keypoints.conservativeResize(200 + wrong, 2);
  std::uniform_real_distribution<float> u(0, 600);
  for (int i = 0; i < wrong; ++i) {
    q.keypoints.row(200 + i) << u(rng), u(rng);
    tentative.matches0.push_back(static_cast<int>(rng() % 200));
  }
  for (const char* estimator : {"magsac", "lo-ransac", "gc-ransac"}) {
    VerifyOptions options;
    options.model = GeometryModel::kHomography;
    options.estimator = estimator;
    options.threshold_px = 2.0;
    const VerifyResult r =
        VerifyMatches(q.keypoints, p.image1.keypoints, tentative, nullptr, nullptr, options);
    EXPECT_EQ(r.status, "ok") << estimator;
    EXPECT_EQ(r.num_matches, 300);
    for (int i = 0; i < 200; ++i) EXPECT_EQ(r.inliers.matches0[i], p.truth[i]) << estimator;
    EXPECT_LE(r.num_inliers, 202) << estimator;  // a wrong match may fall within 2 px by chance
    EXPECT_GE(r.num_inliers, 200) << estimator;
  }
  // The fundamental matrix also explains homography-related points.
  VerifyOptions f;
  const VerifyResult rf =
      VerifyMatches(q.keypoints, p.image1.keypoints, tentative, nullptr, nullptr, f);
  EXPECT_EQ(rf.status, "ok");
  EXPECT_GE(rf.num_inliers, 195);
}

TEST(Verify, EssentialMatrixWithKnownCameras) {
  std::mt19937 rng(13);
  const Camera cam0 =
      Camera::Create(CameraModelId::kSimpleRadial, 640, 480, {500, 320, 240, -0.05});
  const Camera cam1 = Camera::CreatePinhole(800, 600, 620, 610, 400, 300);
  // Points in front of both cameras; camera 1 is moved 1 m right and turned 10 degrees.
  const Eigen::Matrix3d r =
      Eigen::AngleAxisd(10 * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::Vector3d t(-1, 0.1, 0.2);
  std::uniform_real_distribution<double> ux(-4, 4), uz(6, 20);
  KeypointMatrix k0(0, 2), k1(0, 2);
  Matches m;
  while (k0.rows() < 150) {
    const Eigen::Vector3d x(ux(rng), ux(rng) * 0.7, uz(rng));
    const auto a = cam0.Project(x), b = cam1.Project(r * x + t);
    if (!a || !b || !cam0.IsInside(*a) || !cam1.IsInside(*b)) continue;
    k0.conservativeResize(k0.rows() + 1, 2);
    k1.conservativeResize(k1.rows() + 1, 2);
    k0.row(k0.rows() - 1) = (*a - Eigen::Vector2d(0.5, 0.5)).cast<float>().transpose();
    k1.row(k1.rows() - 1) = (*b - Eigen::Vector2d(0.5, 0.5)).cast<float>().transpose();
    m.matches0.push_back(static_cast<int>(k0.rows() - 1));
  }
  // 50 wrong matches.
  for (int i = 0; i < 50; ++i) std::swap(m.matches0[i], m.matches0[149 - i]);
  VerifyOptions options;
  options.model = GeometryModel::kEssential;
  options.threshold_px = 1.0;
  const VerifyResult res = VerifyMatches(k0, k1, m, &cam0, &cam1, options);
  EXPECT_EQ(res.status, "ok");
  EXPECT_GE(res.num_inliers, 48);
  EXPECT_LE(res.num_inliers, 56);
  for (int i = 50; i < 100; ++i) EXPECT_EQ(res.inliers.matches0[i], i);
  EXPECT_THROW(VerifyMatches(k0, k1, m, nullptr, &cam1, options), Error);
}

// Panoramas (thesis Sec. 2.2): the essential matrix on bearings, points in every direction;
// a perspective image against a panorama too; the pixel models are refused.
TEST(Verify, EssentialBetweenPanoramasUsesBearings) {
  std::mt19937 rng(11);
  const EquirectangularCamera pano = EquirectangularCamera::Create(1024, 512);
  const Camera pinhole = Camera::CreatePinhole(640, 480, 500, 500, 320, 240);
  const Eigen::Matrix3d r =
      Eigen::AngleAxisd(1.9, Eigen::Vector3d(1, 0.2, 0.3).normalized()).toRotationMatrix();
  const Eigen::Vector3d t(2.5, 0.3, -1.0);
  std::normal_distribution<double> g(0, 1);
  std::uniform_real_distribution<double> distance(3, 25);
  for (const bool mixed : {false, true}) {
    KeypointMatrix k0(0, 2), k1(0, 2);
    Matches m;
    while (k0.rows() < 200) {
      const Eigen::Vector3d x =
          Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized() * distance(rng);
      Eigen::Vector2d a;
      if (mixed) {
        const auto p = pinhole.Project(x);
        if (!p || !pinhole.IsInside(*p)) continue;
        a = *p;
      } else {
        a = pano.Pixel(x);
      }
      const Eigen::Vector2d b = pano.Pixel(r * x + t);
      k0.conservativeResize(k0.rows() + 1, 2);
      k1.conservativeResize(k1.rows() + 1, 2);
      k0.row(k0.rows() - 1) = (a - Eigen::Vector2d(0.5, 0.5)).cast<float>().transpose();
      k1.row(k1.rows() - 1) = (b - Eigen::Vector2d(0.5, 0.5)).cast<float>().transpose();
      m.matches0.push_back(static_cast<int>(k0.rows() - 1));
    }
    for (int i = 0; i < 30; ++i) std::swap(m.matches0[i], m.matches0[199 - i]);  // 60 wrong
    VerifyOptions options;
    options.model = GeometryModel::kEssential;
    options.threshold_px = 1.0;
    const ImageCamera camera0 = mixed ? ImageCamera(&pinhole) : ImageCamera(&pano);
    const VerifyResult res = VerifyMatches(k0, k1, m, camera0, &pano, options);
    ASSERT_EQ(res.status, "ok") << mixed;
    // The wrong matches may fall near an epipolar plane by chance; the right ones all hold.
    for (int i = 30; i < 170; ++i) EXPECT_EQ(res.inliers.matches0[i], i) << mixed;
    EXPECT_GE(res.num_inliers, 140);
    EXPECT_LE(res.num_inliers, 146);
    options.model = GeometryModel::kFundamental;
    EXPECT_THROW(VerifyMatches(k0, k1, m, camera0, &pano, options), Error);
    options.model = GeometryModel::kEssential;
    EXPECT_THROW(VerifyMatches(k0, k1, m, nullptr, &pano, options), Error);
    Matches seven;
    seven.matches0 = {40, 41, 42, 43, 44, 45, 46};
    EXPECT_EQ(VerifyMatches(k0, k1, seven, camera0, &pano, options).status, "too_few_matches");
  }
}

TEST(Verify, DegenerateAndTooFewMatchesAreRecordedOutcomes) {
  KeypointMatrix same(20, 2);
  same.setConstant(100);  // every keypoint at one position
  Matches m;
  for (int i = 0; i < 20; ++i) m.matches0.push_back(i);
  for (GeometryModel model : {GeometryModel::kHomography, GeometryModel::kFundamental}) {
    VerifyOptions options;
    options.model = model;
    const VerifyResult r = VerifyMatches(same, same, m, nullptr, nullptr, options);
    EXPECT_NE(r.status, "ok") << GeometryModelName(model);
    EXPECT_EQ(r.num_inliers, 0);
  }
  Matches few;
  few.matches0 = {0, 1, 2};
  const VerifyResult r = VerifyMatches(same, same, few, nullptr, nullptr, VerifyOptions());
  EXPECT_EQ(r.status, "too_few_matches");
  EXPECT_EQ(r.num_matches, 3);
  m.matches0[3] = 99;  // out of range
  EXPECT_THROW(VerifyMatches(same, same, m, nullptr, nullptr, VerifyOptions()), Error);
  EXPECT_THROW(GeometryModelFromName("affine"), UsageError);
}

// Thesis Eq. 1.3: verified first by inliers (ties by retrieval rank), then the rest in
// retrieval order.
TEST(Verify, RerankByInliersIsEquationOnePointThree) {
  std::vector<RankedCandidate> candidates;
  for (int inliers : {3, 40, 15, 0, 40, 14, 99}) {
    RankedCandidate c;
    c.retrieval_rank = static_cast<int>(candidates.size());
    c.image = "db" + std::to_string(c.retrieval_rank);
    c.result.num_inliers = inliers;
    candidates.push_back(c);
  }
  RerankByInliers(&candidates, 15);
  std::vector<std::string> order;
  for (const RankedCandidate& c : candidates) order.push_back(c.image);
  EXPECT_EQ(order, (std::vector<std::string>{"db6", "db1", "db4", "db2", "db0", "db3", "db5"}));
}

}  // namespace
}  // namespace vloc
