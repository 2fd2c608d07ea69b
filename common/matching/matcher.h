#pragma once
// Descriptor matching between a query image and database images (thesis Sec. 1.2.3, 2.2, 3.4.1:
// tentative matches for spatial verification): nearest neighbours with Lowe's ratio test
// (configurable, off for indoor scenes as in Sec. 4.5.3), an optional mutual check, and a
// one-to-one constraint.
//
// Speed: the query is matched against up to 200 database images, so the query's descriptors
// are indexed once (libflann: a hierarchical k-means tree by default, or a randomized
// kd-forest) and every database descriptor is looked up in that index. The k-means tree is
// the default because it is reproducible: Debian's FLANN 1.9 seeds the kd-forest's shuffle
// from std::random_device, so kd-tree matches change from run to run (and shards would not
// equal the unsharded run). The ratio test is therefore applied in the database -> query
// direction (the two nearest query descriptors of each database descriptor); each query
// keypoint then keeps only its closest database keypoint. The mutual check, when asked, looks
// the surviving query descriptors up in the database image by brute force (only those few
// hundred, not all of them). `exact` replaces the index by brute force.

#include <memory>
#include <string>

#include <Eigen/Core>

#include "common/io/features_h5.h"
#include "common/matching/knn.h"

namespace vloc {

struct MatchOptions {
  double ratio = 0.8;            // Lowe's ratio on distances (not squared); >= 1 or 0 disables it
  bool mutual = false;           // keep a match only if each descriptor is the other's nearest
  bool exact = false;            // brute-force nearest neighbours instead of kd-trees
  std::string index = "kmeans";  // kmeans (reproducible) | kdtree (not reproducible, above)
  int branching = 16;            // k-means tree branching factor
  int trees = 4;                 // randomized kd-trees (index = kdtree)
  int checks = 32;               // leaves visited per lookup (FLANN's accuracy/speed knob)
  // Distance cap (not squared; RootSIFT descriptors have unit L2 norm, so distances lie in
  // [0, 2]); 0 disables it.
  double max_distance = 0;

  void Check() const;
};

DescriptorRows ToRows(const DescriptorMatrix& descriptors_dxn);

class QueryMatcher {
 public:
  // `query_descriptors` is D x N as stored (features_h5.h). An empty set is allowed: every
  // match list is then empty.
  QueryMatcher(const DescriptorMatrix& query_descriptors, const MatchOptions& options);
  ~QueryMatcher();
  QueryMatcher(const QueryMatcher&) = delete;
  QueryMatcher& operator=(const QueryMatcher&) = delete;

  // Matches of the query (image 0) into a database image (image 1): for each query keypoint
  // the index of its database keypoint or -1, with the score 1 - d^2 / 2 (d the descriptor
  // distance; the cosine similarity for unit-norm descriptors such as RootSIFT), 0 if none.
  // Thread-safe (lookups only read the index). Throws Error if the dimensions differ.
  Matches Match(const DescriptorMatrix& database_descriptors) const;

  int num_query() const { return static_cast<int>(query_.rows()); }

 private:
  struct Index;
  MatchOptions options_;
  DescriptorRows query_;
  std::unique_ptr<Index> index_;
};

}  // namespace vloc
