#include "stages/train/train.h"

#include <atomic>
#include <memory>
#include <thread>

#include "common/image/image_io.h"
#include "common/features/chunklets.h"
#include "common/io/dataset_options.h"
#include "common/io/features_h5.h"
#include "common/matching/mahalanobis.h"
#include "common/io/provenance.h"
#include "common/retrieval/bow.h"
#include "common/retrieval/densevlad.h"
#include "common/retrieval/kmeans.h"
#include "common/retrieval/vlad.h"
#include "common/util/cli.h"
#include "common/util/error.h"
#include "common/util/logging.h"
#include "common/util/parallel.h"
#include "common/util/progress.h"
#include "common/util/random.h"
#include "common/util/resources.h"
#include "stages/extract/extract.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

// `count` images spread evenly over the sorted list (all if count <= 0 or >= size).
template <typename T>
std::vector<T> Spread(const std::vector<T>& images, int count) {
  if (count <= 0 || count >= static_cast<int>(images.size())) return images;
  std::vector<T> out;
  for (int i = 0; i < count; ++i)
    out.push_back(images[static_cast<size_t>(i) * images.size() / count]);
  return out;
}

// Runs `work(i)` for i in [0, n) on `threads` threads with a progress bar.
void ParallelFor(size_t n, int threads, const char* label,
                 const std::function<void(size_t)>& work) {
  Progress progress(label, n);
  std::atomic<size_t> next{0};
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) {
    pool.emplace_back([&] {
      for (size_t i = next++; i < n; i = next++) {
        work(i);
        progress.Tick();
      }
    });
  }
  for (std::thread& t : pool) t.join();
}

}  // namespace

const NameTable<TrainType>& TrainTypeNames() {
  static const NameTable<TrainType> table = {
      {"densevlad", TrainType::kDenseVlad}, {"bow", TrainType::kBow}, {"rca", TrainType::kRca}};
  return table;
}

void TrainOptions::Check() const {
  CheckOption(!dataset.empty() && !output.empty(), "--dataset and --output are required");
  CheckOption(clusters >= 2 && clusters <= 4096, "--clusters must be 2..4096");
  CheckOption(words >= 2, "--words must be >= 2");
  CheckOption(codebook_images >= 1 && descriptors_per_image >= 1,
              "--codebook-images and --descriptors-per-image must be >= 1");
  CheckOption(pca_images >= 0 && pca_dims >= 0, "--pca-images and --pca-dims must be >= 0");
  CheckOption(kmeans_iterations >= 1, "--kmeans-iterations must be >= 1");
  CheckOption(threads >= 0, "--threads must be >= 0");
  CheckOption(pca_datasets.empty() || type == TrainType::kDenseVlad,
              "--pca-dataset applies to --type densevlad");
  for (const fs::path& d : pca_datasets)
    CheckOption(fs::is_directory(d), "--pca-dataset " + d.string() + ": no such dataset folder");
  CheckOption(type != TrainType::kRca || !features.empty(),
              "--type rca needs --features (vloc-extract --feature chunklet-sift of the mapping)");
  dense.Check();
  sift.Check();
}

void AddTrainOptions(CLI::App& app, TrainOptions* o) {
  app.add_option("--dataset", o->dataset, "dataset root (its mapping images are used)")->required();
  AddDatasetPartOptions(app, &o->parts);
  app.add_option("--output,-o", o->output, "output model (HDF5)")->required();
  AddNamedOption(app, "--type", &o->type, TrainTypeNames(), "the model trained");
  app.add_option("--features", o->features, "rca: chunklet-sift features of the mapping images");
  app.add_option("--clusters", o->clusters, "DenseVLAD codebook size")->capture_default_str();
  app.add_option("--words", o->words, "BoW vocabulary size")->capture_default_str();
  app.add_option("--codebook-images", o->codebook_images, "images sampled for k-means")
      ->capture_default_str();
  app.add_option("--descriptors-per-image", o->descriptors_per_image,
                 "dense descriptors kept per image")
      ->capture_default_str();
  app.add_option("--pca-images", o->pca_images, "images for PCA (0 = all)")->capture_default_str();
  app.add_option("--pca-dataset", o->pca_datasets,
                 "train the PCA on this dataset's mapping images (default: the database's); "
                 "repeat it to pool several");
  app.add_option("--pca-dims", o->pca_dims, "dimensions after PCA whitening (0 = no PCA)")
      ->capture_default_str();
  app.add_option("--kmeans-iterations", o->kmeans_iterations, "Lloyd iterations")
      ->capture_default_str();
  app.add_option("--seed", o->seed, "random seed")->capture_default_str();
  app.add_option("--threads", o->threads, "worker threads (0 = all cores)")->capture_default_str();
  app.add_option("--stride", o->dense.stride_px, "dense SIFT grid step, px")->capture_default_str();
  app.add_option("--dense-max-image-side", o->dense.max_image_side, "dense SIFT image size, px")
      ->capture_default_str();
  AddSiftOptions(app, &o->sift, "BoW SIFT");
}

namespace {

// Eq. 2.8 over every database image's chunklets.
int TrainRca(const TrainOptions& options, const std::vector<std::string>& images,
             Provenance* provenance) {
  const H5File file = OpenFeatureFile(options.features, kLocalFeaturesFormat);
  std::unique_ptr<CommonCovariance> common;
  Progress progress("rca", images.size());
  for (const std::string& image : images) {
    const DescriptorVariation v = ReadDescriptorVariation(file, image);
    if (!common) common = std::make_unique<CommonCovariance>(static_cast<int>(v.basis.rows()));
    if (v.basis.cols() > 0) common->Add(v);
    progress.Tick();
  }
  progress.Finish();
  if (!common || common->features() == 0)
    throw Error(options.features.string() + ": no chunklet of more than one feature to train on");
  RcaModel model{common->Covariance(), common->features()};
  WriteRcaModel(options.output, model);
  provenance->AddInput(options.features);
  provenance->AddOutput(options.output);
  provenance->SetCount("features", model.features);
  provenance->SetCount("images", static_cast<int64_t>(images.size()));
  provenance->WriteFor(options.output);
  VLOC_LOG(Info) << "RCA covariance from " << model.features << " features of " << images.size()
                 << " images -> " << options.output.string();
  return kExitOk;
}

}  // namespace

int RunTrain(const TrainOptions& options, const nlohmann::json& resolved_options) {
  Provenance provenance("vloc-train", resolved_options);
  WallTimer timer;
  fs::path records_root;
  const std::vector<std::string> images =
      DatasetImages(options.dataset, options.parts, DatasetPart::kMapping, &records_root);
  if (images.empty()) throw Error(options.dataset.string() + ": no database images to train on");
  if (options.type == TrainType::kRca) return TrainRca(options, images, &provenance);
  const int threads = ResolveThreads(options.threads);

  // 1. Codebook: k-means over a sample of dense RootSIFT descriptors (BoW: detected RootSIFT).
  const bool bow = options.type == TrainType::kBow;
  SiftOptions sift = options.sift;
  sift.root_sift = true;
  const std::vector<std::string> codebook_images = Spread(images, options.codebook_images);
  std::vector<DescriptorMatrix> samples(codebook_images.size());
  ParallelFor(codebook_images.size(), threads, bow ? "sift" : "dense sift", [&](size_t i) {
    const cv::Mat gray = ReadImage(records_root / codebook_images[i], ColorMode::kGray);
    const DescriptorMatrix d =
        bow ? ExtractSift(gray, sift).descriptors : DenseRootSift(gray, options.dense);
    if (d.cols() == 0) {
      samples[i] = DescriptorMatrix(128, 0);
      return;
    }
    Random rng(DeriveSeed(options.seed, i));
    const int keep = std::min<int>(options.descriptors_per_image, static_cast<int>(d.cols()));
    DescriptorMatrix picked(128, keep);
    for (int k = 0; k < keep; ++k) picked.col(k) = d.col(rng.Int(static_cast<int>(d.cols())));
    samples[i] = picked;
  });
  Eigen::Index total = 0;
  for (const auto& s : samples) total += s.cols();
  Eigen::MatrixXf data(128, total);
  Eigen::Index offset = 0;
  for (const auto& s : samples) {
    data.middleCols(offset, s.cols()) = s;
    offset += s.cols();
  }
  VLOC_LOG(Info) << "k-means: " << total << " descriptors from " << codebook_images.size()
                 << " images, " << (bow ? options.words : options.clusters) << " clusters";
  provenance.AddPhaseSeconds("sample", timer.Seconds());
  timer.Restart();
  if (bow) {
    if (total < options.words) {
      throw Error("BoW training: " + std::to_string(total) + " descriptors from " +
                  std::to_string(codebook_images.size()) + " images are fewer than --words " +
                  std::to_string(options.words) +
                  "; sample more (--codebook-images, --descriptors-per-image) or use fewer words");
    }
    BowTrainOptions train;
    train.words = options.words;
    train.iterations = options.kmeans_iterations;
    train.seed = options.seed;
    train.threads = threads;
    BowModel model = TrainBow(data, train);
    model.sift = sift;
    provenance.AddPhaseSeconds("kmeans", timer.Seconds());
    WriteBowModel(options.output, model);
    provenance.AddInput(options.dataset);
    provenance.AddOutput(options.output);
    provenance.SetCount("codebook_descriptors", total);
    provenance.SetCount("words", options.words);
    provenance.WriteFor(options.output);
    return kExitOk;
  }
  KMeansOptions kmeans;
  kmeans.clusters = options.clusters;
  kmeans.iterations = options.kmeans_iterations;
  kmeans.seed = options.seed;
  kmeans.threads = threads;
  double inertia = 0;
  DenseVladModel model;
  model.dense = options.dense;
  model.codebook = KMeans(data, kmeans, &inertia);
  provenance.AddPhaseSeconds("kmeans", timer.Seconds());

  // 2. PCA whitening of the VLAD vectors.
  if (options.pca_dims > 0) {
    timer.Restart();
    // The PCA's images: the database's, or those of the --pca-dataset folders pooled, each
    // with the records root it is read from.
    std::vector<std::pair<fs::path, std::string>> pca_pool;
    std::string pca_source = options.dataset.string();
    if (options.pca_datasets.empty()) {
      for (const std::string& image : images) pca_pool.emplace_back(records_root, image);
    } else {
      pca_source.clear();
      for (const fs::path& d : options.pca_datasets) {
        fs::path root;
        const std::vector<std::string> found =
            DatasetImages(d, DatasetParts{}, DatasetPart::kMapping, &root);
        if (found.empty()) throw Error(d.string() + ": no mapping images to train the PCA");
        for (const std::string& image : found) pca_pool.emplace_back(root, image);
        provenance.AddInput(d);
        pca_source += (pca_source.empty() ? "" : ",") + d.string();
      }
      if (pca_pool.size() < 2)
        throw Error("--pca-dataset: fewer than 2 mapping images to train the PCA");
    }
    const std::vector<std::pair<fs::path, std::string>> pca_images =
        Spread(pca_pool, options.pca_images);
    Eigen::MatrixXf vlads(options.clusters * 128, static_cast<Eigen::Index>(pca_images.size()));
    ParallelFor(pca_images.size(), threads, "vlad", [&](size_t i) {
      vlads.col(static_cast<Eigen::Index>(i)) = Vlad(
          DenseRootSift(ReadImage(pca_images[i].first / pca_images[i].second, ColorMode::kGray),
                        options.dense),
          model.codebook);
    });
    model.pca = TrainPcaWhitening(vlads, options.pca_dims);
    VLOC_LOG(Info) << "PCA whitening: " << vlads.rows() << " -> " << model.pca.output_dims()
                   << " dims from " << pca_images.size() << " images of " << pca_source;
    if (model.pca.output_dims() < options.pca_dims) {
      VLOC_LOG(Warning) << "PCA keeps " << model.pca.output_dims() << " of the " << options.pca_dims
                        << " dimensions asked for: at most (images - 1); " << options.pca_dims + 1
                        << " or more training images (--pca-images, --pca-dataset) give them all";
    }
    provenance.AddPhaseSeconds("pca", timer.Seconds());
    provenance.SetCount("pca_images", static_cast<int64_t>(pca_images.size()));
    provenance.SetCount("pca_pool_images", static_cast<int64_t>(pca_pool.size()));
    provenance.SetCount("pca_dims", static_cast<int64_t>(model.pca.output_dims()));
    provenance.SetNote("pca_dataset", pca_source);
  }
  WriteDenseVladModel(options.output, model);
  provenance.AddInput(options.dataset);
  provenance.AddOutput(options.output);
  provenance.SetCount("codebook_descriptors", total);
  provenance.SetCount("dims", model.dims());
  provenance.SetNote("kmeans_inertia", inertia);
  provenance.WriteFor(options.output);
  return kExitOk;
}

}  // namespace vloc
