#pragma once
// k-nearest-neighbour search over descriptor rows, shared by the matchers: brute force, and
// libflann's hierarchical k-means tree seeded so that an index depends on its data alone.

#include <filesystem>
#include <memory>
#include <string>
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

  // Saved indices: building a k-means tree over millions of descriptors takes minutes, loading
  // one seconds. The file is a header (format vloc.knn_index, version, the reference's rows,
  // columns and checksum, the parameters, the checksum of what follows), then FLANN's own
  // serialization of the trees. Save writes it atomically (a temporary, renamed); throws Error.
  void Save(const std::filesystem::path& path) const;
  // The index saved at `path`, over `reference` (the same rows it was built over) and built
  // with `params`; nullptr, with the reason in *why, when there is no such file or it does not
  // fit: another format or version, other data or parameters, or damaged bytes (checked
  // before FLANN reads them).
  static std::unique_ptr<KnnIndex> Load(const DescriptorRows& reference, const Params& params,
                                        const std::filesystem::path& path, std::string* why);

 private:
  struct Impl;
  KnnIndex(const DescriptorRows& reference, const Params& params, std::unique_ptr<Impl> impl);
  static std::unique_ptr<KnnIndex> LoadChecked(const DescriptorRows& reference,
                                               const Params& params,
                                               const std::filesystem::path& path, std::string* why);
  const DescriptorRows& reference_;
  Params params_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace vloc
