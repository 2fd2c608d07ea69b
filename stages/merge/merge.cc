#include "stages/merge/merge.h"

#include <fstream>
#include <set>

#include "common/io/features_h5.h"
#include "common/io/format.h"
#include "common/io/provenance.h"
#include "common/io/text_artifacts.h"
#include "common/retrieval/bow.h"
#include "common/util/atomic_file.h"
#include "common/util/error.h"
#include "common/util/logging.h"
#include "common/util/shard.h"
#include "common/util/text.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

struct Kind {
  const FormatId* format;
  const char* leaf;  // dataset that marks an item's group
};

// The artifact kind of an HDF5 shard, from its stamp.
Kind DetectKind(const H5File& file) {
  for (const Kind& k :
       {Kind{&kLocalFeaturesFormat, "keypoints"}, Kind{&kGlobalFeaturesFormat, "global_descriptor"},
        Kind{&kMatchesFormat, "matches0"}, Kind{&kBowFeaturesFormat, "signatures"}}) {
    if (file.HasRootAttribute("vloc_format") &&
        file.GetRootStringAttribute("vloc_format") == std::string("vloc.") + k.format->name) {
      file.CheckFormatStamp(*k.format);
      return k;
    }
  }
  throw FormatError(file.path(), "not a vloc features, global features or matches file");
}

void MergeHdf5(const std::vector<fs::path>& shards, const fs::path& output,
               Provenance* provenance) {
  std::vector<H5File> files;
  for (const fs::path& s : shards) files.emplace_back(s, H5File::Mode::kRead);
  const Kind kind = DetectKind(files[0]);
  std::map<std::string, size_t> owner;  // item -> shard
  for (size_t k = 0; k < files.size(); ++k) {
    const Kind other = DetectKind(files[k]);
    if (other.format != kind.format) {
      throw FormatError(shards[k].string(), std::string("is vloc.") + other.format->name +
                                                ", shard 0 is vloc." + kind.format->name);
    }
    for (const std::string& item : files[k].GroupsWithDataset(kind.leaf)) {
      auto [it, inserted] = owner.emplace(item, k);
      if (!inserted) {
        throw FormatError(shards[k].string(),
                          "item '" + item + "' is also in " + shards[it->second].string() +
                              " (shards overlap: were they made with the same N?)");
      }
    }
  }
  AtomicFile file(output);
  {
    H5File out(file.temp_path(), H5File::Mode::kCreate);
    out.StampFormat(*kind.format);
    // BoW features carry their vocabulary size; every shard must agree.
    if (files[0].HasRootAttribute(kBowWordsAttribute)) {
      const int64_t words = files[0].GetRootIntAttribute(kBowWordsAttribute);
      for (size_t k = 1; k < files.size(); ++k) {
        if (!files[k].HasRootAttribute(kBowWordsAttribute) ||
            files[k].GetRootIntAttribute(kBowWordsAttribute) != words) {
          throw FormatError(shards[k].string(), "made with another BoW vocabulary than shard 0");
        }
      }
      out.SetRootAttribute(kBowWordsAttribute, words);
    }
    for (const auto& [item, k] : owner) out.CopyFrom(files[k], item);  // sorted order
  }
  file.Commit();
  provenance->SetCount("items", static_cast<int64_t>(owner.size()));
}

void MergeText(const std::vector<fs::path>& shards, const fs::path& output,
               Provenance* provenance) {
  std::string header;
  int64_t lines = 0;
  WriteTextFileAtomic(output, [&](std::ostream& out) {
    for (size_t k = 0; k < shards.size(); ++k) {
      LineReader reader(shards[k]);
      std::string line;
      bool first = true;
      while (reader.Next(&line)) {
        if (first && (StartsWith(line, "# vloc format:") || StartsWith(line, "{\"format\""))) {
          if (k == 0) {
            header = line;
            out << line << "\n";
          } else if (line != header) {
            throw FormatError(shards[k].string(), 1,
                              "header '" + line + "' differs from shard 0's '" + header + "'");
          }
          first = false;
          continue;
        }
        first = false;
        out << line << "\n";
        ++lines;
      }
    }
  });
  provenance->SetCount("lines", lines);
}

}  // namespace

void MergeOptions::Check() const {
  CheckOption(!output.empty(), "--output is required");
  CheckOption(shards >= 1, "--shards must be >= 1");
}

void AddMergeOptions(CLI::App& app, MergeOptions* o) {
  app.add_option("--output,-o", o->output, "unsharded output path (shards are found beside it)")
      ->required();
  app.add_option("--shards", o->shards, "number of shards N")->required();
  app.add_flag("--remove-shards", o->remove_shards, "delete the shard files after merging");
}

int RunMerge(const MergeOptions& options, const nlohmann::json& resolved_options) {
  Provenance provenance("vloc-merge", resolved_options);
  std::vector<fs::path> shards;
  for (int k = 0; k < options.shards; ++k) {
    const fs::path shard = ShardedPath(options.output.string(), Shard{k, options.shards});
    if (!fs::exists(shard)) {
      const std::string why =
          fs::exists(PartialPath(shard)) ? " (only its .partial: that shard did not finish)" : "";
      throw Error("shard " + std::to_string(k) + "/" + std::to_string(options.shards) +
                  " is missing: " + shard.string() + why);
    }
    shards.push_back(shard);
    provenance.AddInput(shard);
  }
  const std::string ext = options.output.extension().string();
  if (ext == ".h5" || ext == ".hdf5") {
    MergeHdf5(shards, options.output, &provenance);
  } else {
    MergeText(shards, options.output, &provenance);
  }
  provenance.AddOutput(options.output);
  provenance.WriteFor(options.output);
  if (options.remove_shards) {
    for (const fs::path& s : shards) {
      fs::remove(s);
      fs::remove(ProvenancePath(s));
    }
  }
  VLOC_LOG(Info) << "merged " << shards.size() << " shards into " << options.output.string();
  return kExitOk;
}

}  // namespace vloc
