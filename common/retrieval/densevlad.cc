#include "common/retrieval/densevlad.h"

#include <nlohmann/json.hpp>

#include "common/io/h5_file.h"
#include "common/retrieval/vlad.h"
#include "common/util/atomic_file.h"
#include "common/util/error.h"

namespace vloc {

Eigen::VectorXf DenseVladModel::Describe(const cv::Mat& gray) const {
  const Eigen::VectorXf vlad = Vlad(DenseRootSift(gray, dense), codebook);
  return pca.output_dims() > 0 ? pca.Apply(vlad) : vlad;
}

int DenseVladModel::dims() const {
  return pca.output_dims() > 0 ? pca.output_dims() : static_cast<int>(codebook.size());
}

void WriteDenseVladModel(const std::filesystem::path& path, const DenseVladModel& model) {
  AtomicFile file(path);
  {
    H5File h5(file.temp_path(), H5File::Mode::kCreate);
    h5.StampFormat(kDenseVladModelFormat);
    const nlohmann::json config = {{"stride_px", model.dense.stride_px},
                                   {"region_widths_px", model.dense.region_widths_px},
                                   {"max_image_side", model.dense.max_image_side}};
    h5.SetRootAttribute("vloc_config", config.dump());
    h5.WriteFloat("codebook",
                  {static_cast<uint64_t>(model.codebook.rows()),
                   static_cast<uint64_t>(model.codebook.cols())},
                  model.codebook.data());
    if (model.pca.output_dims() > 0) {
      const PcaWhitening& p = model.pca;
      h5.WriteFloat("pca/mean", {static_cast<uint64_t>(p.mean.size())}, p.mean.data());
      h5.WriteFloat(
          "pca/projection",
          {static_cast<uint64_t>(p.projection.rows()), static_cast<uint64_t>(p.projection.cols())},
          p.projection.data());
      h5.WriteFloat("pca/eigenvalues", {static_cast<uint64_t>(p.eigenvalues.size())},
                    p.eigenvalues.data());
    }
  }
  file.Commit();
}

DenseVladModel ReadDenseVladModel(const std::filesystem::path& path) {
  const H5File h5(path, H5File::Mode::kRead);
  if (!h5.CheckFormatStamp(kDenseVladModelFormat)) {
    throw FormatError(path.string(), "not a vloc DenseVLAD model (train one with vloc-train)");
  }
  DenseVladModel model;
  try {
    const nlohmann::json config = nlohmann::json::parse(h5.GetRootStringAttribute("vloc_config"));
    model.dense.stride_px = config.at("stride_px").get<int>();
    model.dense.region_widths_px = config.at("region_widths_px").get<std::vector<int>>();
    model.dense.max_image_side = config.at("max_image_side").get<int>();
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(path.string(), std::string("invalid vloc_config (") + e.what() + ")");
  }
  std::vector<uint64_t> dims;
  std::vector<float> codebook = h5.ReadFloat("codebook", &dims);
  if (dims.size() != 2 || dims[1] != 128)
    throw FormatError(path.string(), "codebook must be K x 128");
  model.codebook =
      Eigen::Map<RowMatrixXf>(codebook.data(), static_cast<Eigen::Index>(dims[0]), 128);
  if (h5.Exists("pca/projection")) {
    std::vector<float> mean = h5.ReadFloat("pca/mean", &dims);
    model.pca.mean =
        Eigen::Map<Eigen::VectorXf>(mean.data(), static_cast<Eigen::Index>(mean.size()));
    std::vector<float> projection = h5.ReadFloat("pca/projection", &dims);
    if (dims.size() != 2 || dims[1] != mean.size() || mean.size() != codebook.size()) {
      throw FormatError(path.string(), "PCA projection does not match the codebook");
    }
    model.pca.projection = Eigen::Map<RowMatrixXf>(
        projection.data(), static_cast<Eigen::Index>(dims[0]), static_cast<Eigen::Index>(dims[1]));
    std::vector<float> eigenvalues = h5.ReadFloat("pca/eigenvalues", &dims);
    model.pca.eigenvalues = Eigen::Map<Eigen::VectorXf>(
        eigenvalues.data(), static_cast<Eigen::Index>(eigenvalues.size()));
  }
  return model;
}

}  // namespace vloc
