#pragma once
// k-nearest-neighbour search over descriptor rows, shared by the matchers: brute force, and
// libflann's hierarchical k-means tree seeded so that an index depends on its data alone.

#include <memory>
#include <vector>

#include <Eigen/Core>

namespace vloc {

// Row-major N x D descriptors (one row per keypoint), the layout FLANN indexes.
using DescriptorRows = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// The k nearest rows of `reference` for each row of `queries`, squared L2 distances in
// increasing order; entries beyond the reference's size are -1 / +inf.
void BruteForceKnn(const DescriptorRows& reference, const DescriptorRows& queries, int k,
                   std::vector<int>* idx, std::vector<float>* dist);

// A FLANN index over the rows of a matrix (which it references: keep the matrix alive).
class KnnIndex {
 public:
  struct Params {
    bool kdtree = false;  // randomized kd-forest instead of the k-means tree (not reproducible)
    int trees = 4;
    int branching = 16;
  };
  KnnIndex(const DescriptorRows& reference, const Params& params);
  ~KnnIndex();
  KnnIndex(const KnnIndex&) = delete;
  KnnIndex& operator=(const KnnIndex&) = delete;

  // As BruteForceKnn, approximately, visiting `checks` leaves; thread-safe.
  void Search(const DescriptorRows& queries, int k, int checks, std::vector<int>* idx,
              std::vector<float>* dist) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace vloc
