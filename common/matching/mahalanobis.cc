#include "common/matching/mahalanobis.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Eigenvalues>

#include "common/features/chunklets.h"
#include "common/io/h5_file.h"
#include "common/util/atomic_file.h"
#include "common/util/error.h"

namespace vloc {

const NameTable<DescriptorMetric>& DescriptorMetricNames() {
  static const NameTable<DescriptorMetric> table = {{"euclidean", DescriptorMetric::kEuclidean},
                                                    {"common", DescriptorMetric::kCommon},
                                                    {"per-feature", DescriptorMetric::kPerFeature}};
  return table;
}

void TargetMatchOptions::Check() const {
  CheckOption(ratio >= 0, "the ratio must be >= 0 (0 or >= 1 disables the ratio test)");
  CheckOption(eigenvalue_floor > 0, "the eigenvalue floor must be positive");
  CheckOption(prior_weight >= 0, "the prior weight must be >= 0");
  CheckOption(candidates >= 2, "at least 2 candidates are needed for the ratio test");
  CheckOption(checks >= 1, "FLANN checks must be >= 1");
}

Eigen::MatrixXd WhiteningTransform(const Eigen::MatrixXd& covariance, double floor) {
  if (covariance.rows() != covariance.cols() || covariance.rows() == 0)
    throw Error("a covariance must be square and non-empty");
  if (!covariance.allFinite()) throw Error("the covariance has NaN or infinite entries");
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(covariance);
  const Eigen::VectorXd scale = eig.eigenvalues().cwiseMax(floor).cwiseSqrt().cwiseInverse();
  return eig.eigenvectors() * scale.asDiagonal() * eig.eigenvectors().transpose();
}

void WriteRcaModel(const std::filesystem::path& path, const RcaModel& model) {
  const Eigen::Index d = model.covariance.rows();
  if (d == 0 || model.covariance.cols() != d || !model.covariance.allFinite())
    throw Error("an RCA model needs a finite square covariance");
  const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> c =
      model.covariance.cast<float>();
  AtomicFile file(path);
  {
    H5File h5(file.temp_path(), H5File::Mode::kCreate);
    h5.StampFormat(kRcaModelFormat);
    h5.SetRootAttribute("vloc_rca_features", model.features);
    h5.WriteFloat("covariance", {static_cast<uint64_t>(d), static_cast<uint64_t>(d)}, c.data());
  }
  file.Commit();
}

RcaModel ReadRcaModel(const std::filesystem::path& path) {
  const H5File h5(path, H5File::Mode::kRead);
  if (!h5.CheckFormatStamp(kRcaModelFormat))
    throw FormatError(path.string(), "not a vloc RCA model (train one with vloc-train --type rca)");
  std::vector<uint64_t> dims;
  std::vector<float> c = h5.ReadFloat("covariance", &dims);
  if (dims.size() != 2 || dims[0] != dims[1] || dims[0] == 0)
    throw FormatError(path.string(), "'covariance' must be a non-empty D x D matrix");
  RcaModel model;
  const auto d = static_cast<Eigen::Index>(dims[0]);
  model.covariance =
      Eigen::Map<Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(c.data(), d,
                                                                                        d)
          .cast<double>();
  if (!model.covariance.allFinite())
    throw FormatError(path.string(), "the covariance has NaN or infinite entries");
  model.features = h5.GetRootIntAttribute("vloc_rca_features");
  return model;
}

TargetMatcher::TargetMatcher(const DescriptorMatrix& target, const DescriptorVariation* variation,
                             const Eigen::MatrixXd* common, const TargetMatchOptions& options)
    : options_(options), target_(target.transpose()) {
  options_.Check();
  const int n = static_cast<int>(target.cols()), dim = static_cast<int>(target.rows());
  const bool per_feature = options_.metric == DescriptorMetric::kPerFeature;
  if (per_feature && variation == nullptr)
    throw Error(
        "per-feature Mahalanobis matching needs the target's descriptor variation "
        "(chunklet-sift features)");
  if (variation) variation->Check(n, dim);
  const double mean_norm2 = n > 0 ? target_.rowwise().squaredNorm().mean() : 1.0;
  const double floor = options_.eigenvalue_floor * std::max(mean_norm2, 1e-30);
  if (options_.metric == DescriptorMetric::kEuclidean) {
    searched_ = target_;
  } else {
    Eigen::MatrixXd C;
    if (common) {
      C = *common;
    } else {
      CommonCovariance own(dim);
      if (variation) own.Add(*variation);
      if (own.features() == 0 || (variation && variation->basis.cols() == 0))
        throw Error(
            "Mahalanobis matching needs a common covariance (vloc-train --type rca) or "
            "chunklets with more than one feature");
      C = own.Covariance();
    }
    if (C.rows() != dim || C.cols() != dim) {
      throw Error("the common covariance is " + std::to_string(C.rows()) + " x " +
                  std::to_string(C.cols()) + ", the descriptors have dimension " +
                  std::to_string(dim));
    }
    whitening_ = WhiteningTransform(C, floor).cast<float>();
    searched_ = target_ * whitening_.transpose();
  }
  if (per_feature) {
    per_feature_.resize(n);
    std::vector<Eigen::VectorXf> z;
    std::vector<float> w;
    const double kappa = options_.prior_weight;
    for (int i = 0; i < n; ++i) {
      PerFeature& p = per_feature_[i];
      const int size = variation->sizes[i];
      const int first = variation->offsets[i], rank = variation->offsets[i + 1] - first;
      p.first = static_cast<int>(z.size());
      if (size == 1) ++common_fallbacks_;  // no covariance of its own
      if (size == 1 && kappa == 0) {       // the common one
        p.whitened = true;
        p.alpha = 1;
        continue;
      }
      if (kappa == 0) {
        // Sigma_i with eigenvalues raised to the floor: alpha = floor off its span.
        p.alpha = floor;
        for (int k = 0; k < rank; ++k) {
          const double lambda = std::max<double>(variation->eigenvalues[first + k], floor);
          const double weight = 1 - floor / lambda;
          if (weight <= 0) continue;
          z.push_back(variation->basis.col(first + k));
          w.push_back(static_cast<float>(weight));
        }
      } else {
        // W Sigma_i' W^T = a I + Q Q^T, Q = W U sqrt(b Lambda); its eigenvectors z, eigenvalues
        // s from the r x r Gram matrix of Q.
        const double a = kappa / (size + kappa), b = size / (size + kappa);
        p.whitened = true;
        p.alpha = a;
        if (rank > 0) {
          Eigen::MatrixXd Q =
              whitening_.cast<double>() * variation->basis.middleCols(first, rank).cast<double>();
          for (int k = 0; k < rank; ++k)
            Q.col(k) *= std::sqrt(b * variation->eigenvalues[first + k]);
          const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(Q.transpose() * Q);
          for (int k = 0; k < rank; ++k) {
            const double s = eig.eigenvalues()[k];
            if (!(s > 1e-12)) continue;
            z.push_back((Q * eig.eigenvectors().col(k) / std::sqrt(s)).cast<float>());
            w.push_back(static_cast<float>(s / (a + s)));
          }
        }
      }
      p.rank = static_cast<int>(z.size()) - p.first;
    }
    z_.resize(dim, static_cast<Eigen::Index>(z.size()));
    for (size_t k = 0; k < z.size(); ++k) z_.col(static_cast<Eigen::Index>(k)) = z[k];
    weights_ = Eigen::Map<Eigen::VectorXf>(w.data(), static_cast<Eigen::Index>(w.size()));
  }
  if (!options_.exact && n >= 2) index_ = std::make_unique<KnnIndex>(searched_, KnnIndex::Params());
}

TargetMatcher::~TargetMatcher() = default;

double TargetMatcher::Distance2(const float* x, const float* x_whitened, int i) const {
  const PerFeature& p = per_feature_[i];
  const int dim = static_cast<int>(target_.cols());
  thread_local Eigen::VectorXf y;  // no allocation per candidate
  y.resize(dim);
  if (p.whitened) {
    y = Eigen::Map<const Eigen::VectorXf>(x_whitened, dim) - searched_.row(i).transpose();
  } else {
    y = Eigen::Map<const Eigen::VectorXf>(x, dim) - target_.row(i).transpose();
  }
  double s = y.squaredNorm();
  for (int k = 0; k < p.rank; ++k) {
    const double c = z_.col(p.first + k).dot(y);
    s -= weights_[p.first + k] * c * c;
  }
  return std::max(s, 0.0) / p.alpha;
}

Matches TargetMatcher::Match(const DescriptorMatrix& query) const {
  Matches out;
  const int m = static_cast<int>(query.cols()), n = num_target();
  out.matches0.assign(m, -1);
  out.matching_scores0.assign(m, 0.0f);
  if (m == 0 || n == 0) return out;
  if (query.rows() != target_.cols()) {
    throw Error("descriptor dimensions differ: query " + std::to_string(query.rows()) +
                ", target " + std::to_string(target_.cols()));
  }
  const DescriptorRows raw = query.transpose();
  const DescriptorRows searched = options_.metric == DescriptorMetric::kEuclidean
                                      ? raw
                                      : DescriptorRows(raw * whitening_.transpose());
  const bool per_feature = options_.metric == DescriptorMetric::kPerFeature;
  const int k = per_feature ? std::min(options_.candidates, n) : 2;
  std::vector<int> idx;
  std::vector<float> dist;
  if (per_feature && options_.exact) {
    idx.resize(static_cast<size_t>(n) * m);
    for (int j = 0; j < m; ++j)
      for (int i = 0; i < n; ++i) idx[static_cast<size_t>(j) * n + i] = i;
  } else if (index_) {
    index_->Search(searched, k, options_.checks, &idx, &dist);
  } else {
    BruteForceKnn(searched_, searched, k, &idx, &dist);
  }
  const int stride = per_feature && options_.exact ? n : k;
  const bool use_ratio = options_.ratio > 0 && options_.ratio < 1;
  const double ratio2 = options_.ratio * options_.ratio;
  for (int j = 0; j < m; ++j) {
    double best = std::numeric_limits<double>::infinity(), second = best;
    int best_i = -1;
    for (int c = 0; c < stride; ++c) {
      const int i = idx[static_cast<size_t>(j) * stride + c];
      if (i < 0) continue;
      const double d = per_feature ? Distance2(raw.row(j).data(), searched.row(j).data(), i)
                                   : dist[static_cast<size_t>(j) * stride + c];
      if (d < best) {
        second = best;
        best = d, best_i = i;
      } else if (d < second) {
        second = d;
      }
    }
    if (best_i < 0) continue;
    if (use_ratio && std::isfinite(second) && !(best < ratio2 * second)) continue;
    out.matches0[j] = best_i;
    out.matching_scores0[j] = static_cast<float>(1 / (1 + std::sqrt(best)));
  }
  if (options_.mutual) KeepMutual(raw, searched, &out);
  return out;
}

void TargetMatcher::KeepMutual(const DescriptorRows& raw, const DescriptorRows& searched,
                               Matches* out) const {
  const int m = static_cast<int>(raw.rows());
  std::vector<int> targets;  // the matched target features, each once
  std::vector<char> seen(num_target(), 0);
  for (const int i : out->matches0)
    if (i >= 0 && !seen[i]) seen[i] = 1, targets.push_back(i);
  if (targets.empty()) return;
  const bool per_feature = options_.metric == DescriptorMetric::kPerFeature;
  const bool all = per_feature && options_.exact;
  const int k = all ? m : per_feature ? std::min(options_.candidates, m) : 1;
  std::vector<int> idx;
  std::vector<float> dist;
  if (!all) {
    // Brute force: only the matched target features are looked up, among the query's
    // descriptors (as QueryMatcher's mutual check does).
    DescriptorRows subset(static_cast<Eigen::Index>(targets.size()), searched_.cols());
    for (size_t t = 0; t < targets.size(); ++t)
      subset.row(static_cast<Eigen::Index>(t)) = searched_.row(targets[t]);
    BruteForceKnn(searched, subset, k, &idx, &dist);
  }
  std::vector<int> nearest(num_target(), -1);  // each matched target's nearest query
  for (size_t t = 0; t < targets.size(); ++t) {
    const int i = targets[t];
    double best = std::numeric_limits<double>::infinity();
    for (int c = 0; c < k; ++c) {
      const int j = all ? c : idx[t * k + c];
      if (j < 0) continue;
      const double d =
          per_feature ? Distance2(raw.row(j).data(), searched.row(j).data(), i) : dist[t * k + c];
      if (d < best) best = d, nearest[i] = j;
    }
  }
  for (int j = 0; j < m; ++j) {
    const int i = out->matches0[j];
    if (i >= 0 && nearest[i] != j) out->matches0[j] = -1, out->matching_scores0[j] = 0;
  }
}

}  // namespace vloc
