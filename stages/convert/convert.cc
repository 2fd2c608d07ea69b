#include "stages/convert/convert.h"

#include "common/io/dataset_options.h"
#include "common/io/features_h5.h"
#include "common/io/format.h"
#include "common/io/kapture_reconstruction.h"
#include "common/io/provenance.h"
#include "common/io/text_artifacts.h"
#include "common/util/cli.h"
#include "common/util/error.h"
#include "common/util/logging.h"
#include "common/util/progress.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

// The kapture of the chosen part (the folder holding its sensors/) and its image keys.
fs::path PartRoot(const ConvertOptions& options, std::vector<std::string>* images) {
  fs::path records_root;
  *images = DatasetImages(options.dataset, options.parts, options.part, &records_root);
  return records_root.parent_path().parent_path();
}

void ToKapture(const ConvertOptions& options, const fs::path& kapture) {
  if (!options.local_features.empty()) {
    const H5File file = OpenFeatureFile(options.local_features, kLocalFeaturesFormat);
    const std::vector<std::string> names = ListLocalFeatureImages(file);
    Progress progress("to kapture (local)", names.size());
    for (size_t i = 0; i < names.size(); ++i) {
      const LocalFeatures f = ReadLocalFeatures(file, names[i]);
      if (i == 0)
        WriteKaptureLocalTypes(kapture, options.keypoints_type, options.descriptors_type, f);
      WriteKaptureLocalFeatures(kapture, options.keypoints_type, options.descriptors_type, names[i],
                                f);
      progress.Tick();
    }
    progress.Finish();
  }
  if (!options.global_features.empty()) {
    const H5File file = OpenFeatureFile(options.global_features, kGlobalFeaturesFormat);
    for (const std::string& name : ListGlobalDescriptorImages(file))
      WriteKaptureGlobalFeature(kapture, options.global_type, name,
                                ReadGlobalDescriptor(file, name));
  }
}

// The pairs' matches, vloc -> kapture; returns how many pairs had matches.
int MatchesToKapture(const ConvertOptions& options, const fs::path& kapture) {
  const H5File file = OpenFeatureFile(options.matches, kMatchesFormat);
  int written = 0;
  for (const RetrievalPair& p : ReadPairs(options.pairs)) {
    if (!HasMatches(file, p.query, p.database)) continue;
    WriteKaptureMatches(kapture, options.keypoints_type, p.query, p.database,
                        ReadMatches(file, p.query, p.database));
    ++written;
  }
  return written;
}

// The pairs' matches, kapture -> vloc; returns how many pairs had matches.
int MatchesToVloc(const ConvertOptions& options, const fs::path& kapture) {
  H5ArtifactWriter writer(options.matches, kMatchesFormat, /*resume=*/false);
  int written = 0;
  for (const RetrievalPair& p : ReadPairs(options.pairs)) {
    const auto m =
        ReadKaptureMatches(kapture, options.keypoints_type, p.query, p.database,
                           CountKaptureKeypoints(kapture, options.keypoints_type, p.query));
    if (!m) continue;
    WriteMatches(writer.file(), p.query, p.database, *m);
    ++written;
  }
  writer.Commit();
  return written;
}

void ToVloc(const ConvertOptions& options, const fs::path& kapture,
            const std::vector<std::string>& images, Provenance* provenance) {
  if (!options.local_features.empty()) {
    H5ArtifactWriter writer(options.local_features, kLocalFeaturesFormat, /*resume=*/false);
    Progress progress("to vloc (local)", images.size());
    for (const std::string& image : images) {
      WriteLocalFeatures(writer.file(), image,
                         ReadKaptureLocalFeatures(kapture, options.keypoints_type,
                                                  options.descriptors_type, image));
      progress.Tick();
    }
    progress.Finish();
    writer.Commit();
    provenance->AddOutput(options.local_features);
  }
  if (!options.global_features.empty()) {
    H5ArtifactWriter writer(options.global_features, kGlobalFeaturesFormat, /*resume=*/false);
    for (const std::string& image : images)
      WriteGlobalDescriptor(writer.file(), image,
                            ReadKaptureGlobalFeature(kapture, options.global_type, image));
    writer.Commit();
    provenance->AddOutput(options.global_features);
  }
}

}  // namespace

const NameTable<ConvertDirection>& ConvertDirectionNames() {
  static const NameTable<ConvertDirection> table = {{"kapture", ConvertDirection::kToKapture},
                                                    {"vloc", ConvertDirection::kToVloc}};
  return table;
}

void ConvertOptions::Check() const {
  CheckOption(!dataset.empty(), "--dataset is required");
  CheckOption(!local_features.empty() || !global_features.empty() || !matches.empty(),
              "--local-features, --global-features or --matches is required");
  CheckOption(matches.empty() == pairs.empty(), "--matches and --pairs go together");
  for (const std::string& type : {keypoints_type, descriptors_type, global_type})
    CheckOption(!type.empty() && type.find('/') == std::string::npos && type != "." && type != "..",
                "feature type names must be folder names");
}

void AddConvertOptions(CLI::App& app, ConvertOptions* o) {
  AddNamedOption(app, "--to", &o->to, ConvertDirectionNames(),
                 "write kapture's reconstruction/ folder, or vloc's HDF5 features");
  app.add_option("--dataset", o->dataset, "dataset root")->required();
  AddDatasetPartOptions(app, &o->parts);
  AddNamedOption(app, "--part", &o->part, DatasetPartNames(), "whose features");
  app.add_option("--local-features", o->local_features, "vloc local features (HDF5)");
  app.add_option("--global-features", o->global_features, "vloc global features (HDF5)");
  app.add_option("--matches", o->matches, "vloc matches (HDF5, hloc layout)");
  app.add_option("--pairs", o->pairs, "the pairs whose matches are converted");
  app.add_option("--keypoints-type", o->keypoints_type, "kapture keypoints type (folder)")
      ->capture_default_str();
  app.add_option("--descriptors-type", o->descriptors_type, "kapture descriptors type (folder)")
      ->capture_default_str();
  app.add_option("--global-type", o->global_type, "kapture global features type (folder)")
      ->capture_default_str();
}

int RunConvert(const ConvertOptions& options, const nlohmann::json& resolved_options) {
  Provenance provenance("vloc-convert", resolved_options);
  std::vector<std::string> images;
  const fs::path kapture = PartRoot(options, &images);
  if (options.to == ConvertDirection::kToKapture) {
    ToKapture(options, kapture);
    if (!options.matches.empty())
      VLOC_LOG(Info) << MatchesToKapture(options, kapture) << " pairs' matches";
    VLOC_LOG(Info) << "wrote " << (kapture / "reconstruction").string();
    return kExitOk;
  }
  ToVloc(options, kapture, images, &provenance);
  if (!options.matches.empty()) {
    const int pairs = MatchesToVloc(options, kapture);
    provenance.AddInput(options.pairs);
    provenance.AddOutput(options.matches);
    provenance.SetCount("pairs_with_matches", pairs);
  }
  provenance.SetCount("images", static_cast<int64_t>(images.size()));
  for (const fs::path& out : {options.local_features, options.global_features, options.matches})
    if (!out.empty()) provenance.WriteFor(out);
  VLOC_LOG(Info) << images.size() << " images read from " << (kapture / "reconstruction").string();
  return kExitOk;
}

}  // namespace vloc
