#include "stages/extract/extract.h"

#include <atomic>
#include <condition_variable>
#include <map>
#include <memory>
#include <mutex>
#include <thread>

#include "common/features/chunklets.h"
#include "common/features/dense.h"
#include "common/features/panorama.h"
#include "common/localize/dense_network.h"
#include "common/image/image_io.h"
#include "common/io/dataset_options.h"
#include "common/io/features_h5.h"
#include "common/io/kapture.h"
#include "common/io/provenance.h"
#include "common/retrieval/bow.h"
#include "common/retrieval/densevlad.h"
#include "common/util/cli.h"
#include "common/util/error.h"
#include "common/util/logging.h"
#include "common/util/parallel.h"
#include "common/util/progress.h"
#include "common/util/resources.h"
#include "common/util/signals.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

// Results are computed in parallel but written in list order, so the file does not depend
// on thread timing.
// Stops the workers and joins them when the writing loop is left, however it is left.
struct StopAndJoin {
  std::vector<std::thread>* pool;
  std::atomic<bool>* quit;
  ~StopAndJoin() {
    *quit = true;
    for (std::thread& t : *pool) t.join();
  }
};

struct Result {
  bool ok = false;
  std::string error;
  LocalFeatures local;
  DescriptorVariation variation;  // chunklet-sift
  int singletons = 0;             // chunklet-sift: chunklets of one feature
  Eigen::VectorXf global;
  BowFeatures bow;
  double seconds = 0;
};

bool IsGlobal(FeatureKind feature) {
  return feature == FeatureKind::kDenseVlad || feature == FeatureKind::kLearned;
}

// The models of one run and the per-image computation of every --feature. Loading happens in
// the constructor, so a bad model is reported before any work.
class Describer {
 public:
  Describer(const ExtractOptions& options, int threads) : options_(options) {
    switch (options.feature) {
      case FeatureKind::kDenseVlad:
        densevlad_ = ReadDenseVladModel(options.model);
        break;
      case FeatureKind::kBow:
        bow_ = ReadBowModel(options.model);
        break;
      case FeatureKind::kDenseNet:
        dense_network_ = std::make_unique<DenseNetworkPool>(
            options.model, options.learned, std::vector<std::string>{options.dense_layer});
        break;
      case FeatureKind::kLearned:
        // One network per thread: cv::dnn::Net is not thread-safe.
        for (int t = 0; t < threads; ++t)
          networks_.push_back(std::make_unique<LearnedDescriptor>(options.model, options.learned));
        break;
      default:
        break;
    }
  }

  const FormatId& format() const {
    if (IsGlobal(options_.feature)) return kGlobalFeaturesFormat;
    return options_.feature == FeatureKind::kBow ? kBowFeaturesFormat : kLocalFeaturesFormat;
  }
  const BowModel& bow() const { return bow_; }

  // Fills r.local, r.global or r.bow; throws on an unreadable image.
  void Describe(int thread, const fs::path& path, Result* r) const {
    switch (options_.feature) {
      case FeatureKind::kLearned:
        r->global = networks_[thread]->Describe(ReadImage(path, ColorMode::kRgb));
        return;
      case FeatureKind::kDenseVlad:
        r->global = densevlad_.Describe(ReadImage(path, ColorMode::kGray));
        return;
      case FeatureKind::kBow:  // the SIFT settings the vocabulary was trained with
        r->bow =
            bow_.Describe(ExtractSift(ReadImage(path, ColorMode::kGray), bow_.sift).descriptors);
        return;
      case FeatureKind::kDenseNet: {
        const cv::Mat rgb = ReadImage(path, ColorMode::kRgb);
        r->local = KeepTexturedRegions(dense_network_->Describe(rgb).at(0), GrayFromRgb(rgb),
                                       options_.dense_width_px, options_.dense_contrast);
        return;
      }
      case FeatureKind::kDenseSift:
        r->local =
            DenseRootSiftFeatures(ReadImage(path, ColorMode::kGray), options_.dense_stride_px,
                                  options_.dense_width_px, options_.dense_contrast);
        return;
      case FeatureKind::kSift:
        r->local = ExtractSift(ReadImage(path, ColorMode::kGray), options_.sift);
        return;
      case FeatureKind::kPrSift:
        r->local = ExtractPanoramaSift(ReadImage(path, ColorMode::kGray), options_.sift,
                                       options_.panorama);
        return;
      case FeatureKind::kChunkletSift: {
        Chunklets c = GroupChunklets(ExtractViewFeatures(ReadImage(path, ColorMode::kGray),
                                                         options_.sift, options_.view_synthesis, 1),
                                     options_.chunklets);
        r->local = std::move(c.features);
        r->variation = std::move(c.variation);
        r->singletons = c.singletons;
        return;
      }
    }
  }

  // Writes a result; returns its keypoints (BoW: words) for the counts.
  int64_t Write(H5File& file, const std::string& image, const Result& r) const {
    if (IsGlobal(options_.feature)) {
      WriteGlobalDescriptor(file, image, r.global);
      return 0;
    }
    if (options_.feature == FeatureKind::kBow) {
      WriteBowFeatures(file, image, r.bow);
      return static_cast<int64_t>(r.bow.words.size());
    }
    WriteLocalFeatures(file, image, r.local);
    if (options_.feature == FeatureKind::kChunkletSift && options_.chunklet_variation)
      WriteDescriptorVariation(file, image, r.variation);
    return r.local.size();
  }

 private:
  const ExtractOptions& options_;
  DenseVladModel densevlad_;
  BowModel bow_;
  std::unique_ptr<DenseNetworkPool> dense_network_;
  std::vector<std::unique_ptr<LearnedDescriptor>> networks_;
};

}  // namespace

const NameTable<FeatureKind>& FeatureKindNames() {
  static const NameTable<FeatureKind> table = {{"sift", FeatureKind::kSift},
                                               {"densevlad", FeatureKind::kDenseVlad},
                                               {"learned", FeatureKind::kLearned},
                                               {"bow", FeatureKind::kBow},
                                               {"dense-sift", FeatureKind::kDenseSift},
                                               {"dense-net", FeatureKind::kDenseNet},
                                               {"pr-sift", FeatureKind::kPrSift},
                                               {"chunklet-sift", FeatureKind::kChunkletSift}};
  return table;
}

void ExtractOptions::Check() const {
  CheckOption(!dataset.empty(), "--dataset is required");
  CheckOption(dense_stride_px >= 1 && dense_width_px >= 8 && dense_width_px % 8 == 0,
              "--dense-stride-px must be >= 1 and --dense-width-px a multiple of 8");
  CheckOption(feature != FeatureKind::kDenseNet || !dense_layer.empty(),
              "--feature dense-net needs --dense-layer NAME");
  CheckOption(
      feature == FeatureKind::kSift || feature == FeatureKind::kDenseSift ||
          feature == FeatureKind::kPrSift || feature == FeatureKind::kChunkletSift ||
          !model.empty(),
      "--feature " + NameOf(FeatureKindNames(), feature) +
          " needs --model (vloc-train's model, or the network file for learned and dense-net)");
  CheckOption(!output.empty(), "--output is required");
  CheckOption(threads >= 0, "--threads must be >= 0");
  CheckOption(checkpoint_seconds >= 0, "--checkpoint-seconds must be >= 0");
  sift.Check();
  learned.Check();
  panorama.Check();
  view_synthesis.Check();
  chunklets.Check();
}

namespace {

// pr-sift rectifies equirectangular panoramas only: every image of the part must come from a
// camera with a spherical model (common/camera/equirectangular.h).
void CheckPanoramas(const ExtractOptions& o) {
  const KaptureDataset d = ReadKaptureDataset(o.dataset, o.parts);
  const Kapture& k = o.part == DatasetPart::kQuery ? *d.query : d.mapping;
  for (const KaptureRecord& r : k.records_camera) {
    auto s = k.sensors.find(r.device_id);
    if (s != k.sensors.end() && s->second.spherical) continue;
    const std::string model =
        s == k.sensors.end() || s->second.params.empty() ? "no model" : s->second.params[0];
    throw UsageError("--feature pr-sift needs equirectangular panoramas: " + r.path +
                     " is from camera '" + r.device_id + "' (" + model +
                     "); use --feature sift for perspective images");
  }
}

// "WxH" or "0".
void ParseSize(const std::string& text, LearnedOptions* o) {
  if (text == "0") {
    o->width = o->height = 0;
    return;
  }
  const auto x = text.find('x');
  try {
    if (x == std::string::npos) throw std::invalid_argument(text);
    o->width = std::stoi(text.substr(0, x));
    o->height = std::stoi(text.substr(x + 1));
  } catch (const std::exception&) {
    throw UsageError("--dnn-size must be WIDTHxHEIGHT or 0, got '" + text + "'");
  }
}

}  // namespace

void AddSiftOptions(CLI::App& app, SiftOptions* sift, const std::string& what) {
  app.add_option("--max-keypoints", sift->max_keypoints, what + ": keep the strongest N (0 = all)")
      ->capture_default_str();
  app.add_option("--max-image-side", sift->max_image_side,
                 what + ": downscale to this longer side, px (0 = never)")
      ->capture_default_str();
  app.add_flag("--upright", sift->upright, what + ": orientation 0 (gravity-aligned images)");
  app.add_option("--contrast-threshold", sift->contrast_threshold,
                 what + ": DoG contrast threshold")
      ->capture_default_str();
}

void AddExtractOptions(CLI::App& app, ExtractOptions* o) {
  app.add_option("--dataset", o->dataset, "dataset root (mapping/ + query/)")->required();
  AddDatasetPartOptions(app, &o->parts);
  AddNamedOption(app, "--part", &o->part, DatasetPartNames(), "which images");
  AddNamedOption(app, "--feature", &o->feature, FeatureKindNames(), "what to compute");
  app.add_option("--model", o->model,
                 "densevlad / bow: vloc-train's model; learned: the network (.onnx, ...)");
  app.add_option("--output,-o", o->output, "output HDF5 file")->required();
  AddShardOption(app, &o->shard);
  app.add_option("--threads", o->threads, "worker threads (0 = all cores)")->capture_default_str();
  app.add_flag("--overwrite", o->overwrite, "recompute images already in the output");
  app.add_option("--checkpoint-seconds", o->checkpoint_seconds,
                 "seal finished images into the partial output this often (a kill loses less)")
      ->capture_default_str();
  app.add_flag("--skip-unreadable", o->skip_unreadable, "record unreadable images and go on");
  AddSiftOptions(app, &o->sift, "SIFT");
  app.add_flag("!--plain-sift", o->sift.root_sift, "SIFT descriptors instead of RootSIFT");
  app.add_option("--pr-rotations", o->panorama.rotations,
                 "pr-sift: rectifications n (rotations by m pi / n about the x axis)")
      ->capture_default_str();
  app.add_option("--max-chunklets", o->chunklets.max_chunklets,
                 "chunklet-sift: keep the largest N chunklets (0 = all)")
      ->capture_default_str();
  app.add_flag("!--no-chunklet-variation", o->chunklet_variation,
               "chunklet-sift: the chunklets' keypoints and mean descriptors only, without the "
               "descriptor variation Mahalanobis matching needs (about half the size)");
  app.add_option("--dense-stride-px", o->dense_stride_px, "dense-sift: grid step, px")
      ->capture_default_str();
  app.add_option("--dense-layer", o->dense_layer, "dense-net: the feature map's layer name");
  app.add_option("--dense-contrast", o->dense_contrast,
                 "dense-sift, dense-net: mean gradient below which a region is not described")
      ->capture_default_str();
  app.add_option("--dense-width-px", o->dense_width_px,
                 "dense-sift: region width, px (multiple of 8); dense-net: the width of the "
                 "region around each cell that the contrast test looks at")
      ->capture_default_str();
  app.add_option_function<std::string>(
         "--dnn-size", [o](const std::string& v) { ParseSize(v, &o->learned); },
         "learned: network input WIDTHxHEIGHT (0 = the image's size, capped by "
         "--dnn-max-image-side)")
      ->default_str("0");
  app.add_option("--dnn-max-image-side", o->learned.max_image_side,
                 "learned: downscale to this longer side when --dnn-size is 0 (0 = never)")
      ->capture_default_str();
  app.add_option("--dnn-mean", o->learned.mean, "learned: per-channel mean (RGB, in [0, 1])")
      ->expected(3)
      ->capture_default_str();
  app.add_option("--dnn-std", o->learned.std, "learned: per-channel std (RGB, in [0, 1])")
      ->expected(3)
      ->capture_default_str();
  app.add_flag("--dnn-bgr", o->learned.bgr, "learned: feed channels in BGR order");
  app.add_flag("!--dnn-no-normalize", o->learned.l2_normalize,
               "learned: keep the raw output (no L2 normalization)");
  app.add_option("--dnn-output", o->learned.output_layer,
                 "learned: output layer name (default: the network's output)");
}

int RunExtract(const ExtractOptions& options, const nlohmann::json& resolved_options) {
  Provenance provenance("vloc-extract", resolved_options);
  WallTimer total;
  fs::path records_root;
  const std::vector<std::string> all =
      DatasetImages(options.dataset, options.parts, options.part, &records_root);
  const std::vector<std::string> images = SelectShard(all, options.shard);
  const fs::path output = ShardedPath(options.output.string(), options.shard);
  const bool global = IsGlobal(options.feature);
  const int threads = ResolveThreads(options.threads);
  const Describer describer(options, threads);
  if (options.feature == FeatureKind::kPrSift) CheckPanoramas(options);
  if (!options.model.empty()) provenance.AddInput(options.model);
  H5ArtifactWriter writer(output, describer.format(), !options.overwrite);
  if (options.feature == FeatureKind::kBow)
    writer.RequireRootAttribute(kBowWordsAttribute, describer.bow().words());
  std::vector<std::string> todo;
  for (const std::string& image : images) {
    if (!writer.Done(image)) todo.push_back(image);
  }
  if (todo.size() < images.size()) {
    VLOC_LOG(Info) << "resuming: " << images.size() - todo.size() << " of " << images.size()
                   << " images already done";
  }
  VLOC_LOG(Info) << NameOf(FeatureKindNames(), options.feature) << " for " << todo.size() << " "
                 << NameOf(DatasetPartNames(), options.part) << " images -> " << output.string();

  std::vector<Result> results(todo.size());
  std::vector<char> ready(todo.size(), 0);  // guarded by ready_mutex
  std::mutex ready_mutex;
  std::condition_variable ready_signal;
  std::atomic<size_t> next{0};
  std::atomic<bool> quit{false};
  auto worker = [&](int thread) {
    while (!quit) {
      const size_t i = next++;
      if (i >= todo.size()) return;
      Result& r = results[i];
      WallTimer timer;
      try {
        describer.Describe(thread, records_root / todo[i], &r);
        r.ok = true;
      } catch (const std::exception& e) {
        r.error = e.what();
      }
      r.seconds = timer.Seconds();
      {
        std::lock_guard<std::mutex> lock(ready_mutex);
        ready[i] = 1;
      }
      ready_signal.notify_all();
    }
  };
  // The workers stop and are joined however this function is left (a write failing on a full
  // disk, a signal): no std::thread is destroyed joinable.
  std::vector<std::thread> pool;
  const StopAndJoin joiner{&pool, &quit};
  const StopOnSignal stop_on_signal;
  for (int t = 0; t < threads; ++t) pool.emplace_back(worker, t);
  // Write in order as results arrive; keep memory bounded by writing eagerly. Finished images
  // are sealed into a chunk of the partial every few seconds, so a kill loses only those.
  Progress progress("extract", todo.size());
  int failed = 0;
  int64_t keypoints = 0, singletons = 0;
  double compute_seconds = 0;
  nlohmann::json failures = nlohmann::json::array();
  std::string fatal;
  for (size_t i = 0; i < todo.size(); ++i) {
    if (const int signal = StopRequested()) {
      writer.Checkpoint();
      throw Interrupted(signal, "signal " + std::to_string(signal) + " after " + std::to_string(i) +
                                    " of " + std::to_string(todo.size()) +
                                    " images; they are kept in " + writer.partial_path().string() +
                                    " and a rerun resumes");
    }
    {
      std::unique_lock<std::mutex> lock(ready_mutex);
      ready_signal.wait(lock, [&] { return ready[i] != 0; });
    }
    Result& r = results[i];
    compute_seconds += r.seconds;
    if (!r.ok) {
      ++failed;
      failures.push_back({{"image", todo[i]}, {"error", r.error}});
      if (!options.skip_unreadable && fatal.empty()) fatal = r.error;
      VLOC_LOG(Warning) << todo[i] << ": " << r.error;
    } else if (fatal.empty()) {
      keypoints += describer.Write(writer.file(), todo[i], r);
      singletons += r.singletons;
      writer.CheckpointAfter(options.checkpoint_seconds);
    }
    r = Result();  // free memory
    progress.Tick();
  }
  progress.Finish();
  if (!fatal.empty()) {
    writer.Checkpoint();  // keep what was done for a rerun
    throw Error(
        "cannot extract " + failures[0]["image"].get<std::string>() + " (" + fatal +
        "); fix the image or pass --skip-unreadable; finished images are kept for the rerun");
  }
  writer.Commit();
  provenance.AddInput(options.dataset);
  provenance.AddOutput(output);
  provenance.SetCount("images", static_cast<int64_t>(images.size()));
  provenance.SetCount("computed", static_cast<int64_t>(todo.size()) - failed);
  provenance.SetCount("failed", failed);
  if (!global) provenance.SetCount("keypoints", keypoints);
  if (options.feature == FeatureKind::kChunkletSift)
    provenance.SetCount("chunklet_singletons", singletons);

  if (!failures.empty()) provenance.SetNote("failures", failures);
  provenance.AddPhaseSeconds("extract_cpu", compute_seconds);
  provenance.SetNote("seconds_per_image", todo.empty() ? 0.0 : compute_seconds / todo.size());
  provenance.WriteFor(output);
  VLOC_LOG(Info) << "done in " << total.Seconds() << " s ("
                 << (todo.empty() ? 0.0 : compute_seconds / todo.size())
                 << " s per image per thread)";
  return kExitOk;
}

}  // namespace vloc
