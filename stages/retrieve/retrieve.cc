#include "stages/retrieve/retrieve.h"

#include <cmath>
#include <functional>
#include <map>
#include <optional>
#include <memory>

#include "common/io/dataset_options.h"
#include "common/io/features_h5.h"
#include "common/io/kapture.h"
#include "common/io/provenance.h"
#include "common/io/text_artifacts.h"
#include "common/retrieval/faiss_index.h"
#include "common/retrieval/search.h"
#include "common/util/cli.h"
#include "common/util/error.h"
#include "common/util/logging.h"
#include "common/util/resources.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

// Reads the descriptors of `names` in order, checking they agree in length, and hands each to
// `take(i, d)`; returns the dimension (0 for no names).
template <typename Take>
int ForEachDescriptor(const H5File& file, const std::vector<std::string>& names, Take take) {
  int dims = 0;
  for (size_t i = 0; i < names.size(); ++i) {
    const Eigen::VectorXf d = ReadGlobalDescriptor(file, names[i]);
    if (i == 0) dims = static_cast<int>(d.size());
    if (d.size() != dims) {
      throw FormatError(file.path(), "global descriptor of '" + names[i] + "' has " +
                                         std::to_string(d.size()) + " dimensions, others " +
                                         std::to_string(dims));
    }
    take(i, d);
  }
  return dims;
}

RowMatrixXf LoadDescriptors(const H5File& file, const std::vector<std::string>& names) {
  RowMatrixXf out;
  ForEachDescriptor(file, names, [&](size_t i, const Eigen::VectorXf& d) {
    if (i == 0) out.resize(static_cast<Eigen::Index>(names.size()), d.size());
    out.row(static_cast<Eigen::Index>(i)) = d.transpose();
  });
  return out;
}

// The database held at `precision` (decoded block by block at search time).
DescriptorStore LoadStore(const H5File& file, const std::vector<std::string>& names,
                          Precision precision) {
  std::unique_ptr<DescriptorStore> store;
  ForEachDescriptor(file, names, [&](size_t i, const Eigen::VectorXf& d) {
    if (i == 0) {
      store = std::make_unique<DescriptorStore>(static_cast<int>(d.size()), precision);
      store->Reserve(static_cast<int64_t>(names.size()));
    }
    store->Append(d);
  });
  return std::move(*store);
}

// 2D positions (local geo frame) by image key, by the one rule of kapture.h (PositionOfImage).
std::map<std::string, Eigen::Vector2d> Positions(const KaptureDataset& dataset,
                                                 const Kapture& kapture, bool use_trajectory) {
  std::map<std::string, Eigen::Vector2d> positions;
  for (const KaptureRecord& image : kapture.records_camera)
    if (auto p = PositionOfImage(kapture, image, dataset.geo_origin, use_trajectory))
      positions[image.path] = p->local.head<2>();
  return positions;
}

}  // namespace

void RetrieveOptions::Check() const {
  CheckOption(!database.empty() && !queries.empty() && !output.empty(),
              "--database, --queries and --output are required");
  CheckOption(top_k >= 1, "--top-k must be >= 1");
  CheckOption(gps_radius_m >= 0, "--gps-radius-m must be >= 0");
  CheckOption(bow.hamming_threshold >= 0 && bow.hamming_threshold <= kSignatureBits,
              "--hamming-threshold must be 0..64");
  CheckOption(bow.sigma_max > 0 && bow.sigma_min > 0 && bow.sigma_min <= bow.sigma_max,
              "--he-sigma and --he-sigma-min must be > 0 with min <= max");
  CheckOption(bow.density_k >= 0, "--density-k must be >= 0");
  ParsePrecision(precision);
  CheckOption(faiss_params.empty() || !faiss.empty(), "--faiss-params needs --faiss");
  CheckOption(faiss_train_rows >= 1, "--faiss-train-rows must be >= 1");
  CheckOption(precision == "float32" || faiss.empty(),
              "--precision is for exact search; a FAISS index has its own encoding");
  CheckOption(gps_radius_m == 0 || !dataset.empty(),
              "--gps-radius-m needs --dataset (for the GNSS records)");
}

void AddRetrieveOptions(CLI::App& app, RetrieveOptions* o) {
  app.add_option("--database", o->database, "database global descriptors (HDF5)")->required();
  app.add_option("--queries", o->queries, "query global descriptors (HDF5)")->required();
  app.add_option("--output,-o", o->output, "pairs file")->required();
  app.add_option("--top-k", o->top_k, "shortlist length")->capture_default_str();
  AddNamedOption(app, "--pairs-format", &o->pairs_format, PairsStyleNames(),
                 "vloc (stamped, with scores) or hloc (two columns, for hloc's parse_retrieval)");
  app.add_option("--gps-radius-m", o->gps_radius_m, "GPS prior radius, metres (0 = no prior)")
      ->capture_default_str();
  app.add_option("--dataset", o->dataset, "dataset root (GNSS records, for the GPS prior)");
  AddDatasetPartOptions(app, &o->parts);
  AddShardOption(app, &o->shard);
  app.add_option("--faiss", o->faiss,
                 "approximate search with this FAISS index factory string (empty: exact)");
  app.add_option("--nprobe", o->nprobe, "FAISS IVF lists visited per query")->capture_default_str();
  app.add_option("--faiss-params", o->faiss_params,
                 "further FAISS search settings, name=value,... (efSearch, k_factor_rf, "
                 "quantizer_efSearch, ...)");
  app.add_option("--index-file", o->index_file, "cache for the trained FAISS index");
  app.add_option("--faiss-train-rows", o->faiss_train_rows,
                 "FAISS: train on at most this many database descriptors (spread evenly)")
      ->capture_default_str();
  app.add_option("--precision", o->precision,
                 "exact search: hold the database as float32 | float16 | int8")
      ->capture_default_str();
  app.add_option("--hamming-threshold", o->bow.hamming_threshold,
                 "BoW: signatures match within this many bits (of 64)")
      ->capture_default_str();
  app.add_option("--he-sigma", o->bow.sigma_max, "BoW: Hamming weighting bandwidth, bits")
      ->capture_default_str();
  app.add_option("--he-sigma-min", o->bow.sigma_min,
                 "BoW: smallest density-adapted bandwidth, bits")
      ->capture_default_str();
  app.add_option("--density-k", o->bow.density_k,
                 "BoW: Disloc density from the k-th nearest database feature (0 = off)")
      ->capture_default_str();
  app.add_flag("!--no-burstiness", o->bow.burstiness, "BoW: no intra-image burstiness weighting");
}

namespace {

bool IsBowFile(const H5File& file) {
  return file.HasRootAttribute("vloc_format") && file.GetRootStringAttribute("vloc_format") ==
                                                     std::string("vloc.") + kBowFeaturesFormat.name;
}

std::vector<BowFeatures> LoadBow(const H5File& file, const std::vector<std::string>& names) {
  std::vector<BowFeatures> out;
  out.reserve(names.size());
  for (const std::string& name : names) out.push_back(ReadBowFeatures(file, name));
  return out;
}

int64_t BowWords(const H5File& file) {
  if (!file.HasRootAttribute(kBowWordsAttribute))
    throw FormatError(file.path(), "BoW features without their vocabulary size");
  return file.GetRootIntAttribute(kBowWordsAttribute);
}

// The GPS prior (thesis Sec. 3.5.2): per database row its position, per query its prior;
// the filter tests the distance on the fly (no queries x database table). NaN: unknown.
struct GpsPrior {
  std::vector<Eigen::Vector2d> db_xy, prior_xy;
  double radius_m = 0;
  int without_prior = 0;  // queries without a GNSS record: searched against the whole database

  bool Allowed(int query, int database) const {
    if (std::isnan(prior_xy[query].x())) return true;
    return !std::isnan(db_xy[database].x()) &&
           (db_xy[database] - prior_xy[query]).norm() <= radius_m;
  }
};

GpsPrior MakeGpsPrior(const RetrieveOptions& options, const std::vector<std::string>& db_names,
                      const std::vector<std::string>& query_names) {
  const KaptureDataset dataset = ReadKaptureDataset(options.dataset, options.parts);
  if (!dataset.geo_origin || !dataset.query) {
    throw Error(options.dataset.string() +
                ": the GPS prior needs a geo origin (geo_origin.json, --geo-origin, or GNSS "
                "records to derive one) and a query part");
  }
  GpsPrior prior;
  prior.radius_m = options.gps_radius_m;
  const Eigen::Vector2d unknown = Eigen::Vector2d::Constant(NAN);
  const auto db_positions = Positions(dataset, dataset.mapping, true);
  const auto query_positions = Positions(dataset, *dataset.query, false);
  for (const std::string& name : db_names) {
    auto p = db_positions.find(name);
    prior.db_xy.push_back(p == db_positions.end() ? unknown : p->second);
  }
  for (const std::string& name : query_names) {
    auto p = query_positions.find(name);
    if (p == query_positions.end()) ++prior.without_prior;
    prior.prior_xy.push_back(p == query_positions.end() ? unknown : p->second);
  }
  if (prior.without_prior > 0)
    VLOC_LOG(Warning) << prior.without_prior
                      << " queries have no GPS prior: searched the whole database";
  return prior;
}

// FAISS search (its time in `search_seconds`, the index's in the provenance): the index read from
// --index-file when it exists (and matches the database), else built and, with --index-file,
// written. The database is streamed from its file, never held whole (10^6 x 4096 floats are
// 16 GB): the index is trained on at most --faiss-train-rows descriptors spread evenly over the
// sorted names, then filled kAddChunk descriptors at a time.
constexpr size_t kAddChunk = 20000;
std::vector<std::vector<Neighbour>> SearchFaiss(
    const RetrieveOptions& options, const H5File& db_file, const std::vector<std::string>& db_names,
    const RowMatrixXf& queries, const std::function<bool(int, int)>& allowed,
    Provenance* provenance, double* search_seconds, int64_t* index_bytes) {
  WallTimer timer;
  std::unique_ptr<FaissIndex> index;
  const int dims = static_cast<int>(ReadGlobalDescriptor(db_file, db_names.front()).size());
  if (queries.rows() > 0 && queries.cols() != dims) {
    throw Error(options.queries.string() + ": query descriptors have " +
                std::to_string(queries.cols()) + " dimensions, the database " +
                std::to_string(dims));
  }
  if (!options.index_file.empty() && fs::exists(options.index_file)) {
    index = std::make_unique<FaissIndex>(options.index_file, options.nprobe, options.faiss_params);
    if (index->size() != static_cast<int64_t>(db_names.size()) || index->dims() != dims) {
      throw Error(options.index_file.string() + ": index holds " + std::to_string(index->size()) +
                  " vectors of " + std::to_string(index->dims()) + " dims, the database " +
                  std::to_string(db_names.size()) + " of " + std::to_string(dims) +
                  "; delete it to rebuild");
    }
  } else {
    FaissOptions faiss_options;
    faiss_options.factory = options.faiss;
    faiss_options.nprobe = options.nprobe;
    faiss_options.params = options.faiss_params;
    const size_t n = db_names.size();
    const size_t sample = std::min(n, static_cast<size_t>(options.faiss_train_rows));
    std::vector<std::string> training_names;
    for (size_t i = 0; i < sample; ++i) training_names.push_back(db_names[i * n / sample]);
    index = std::make_unique<FaissIndex>(LoadDescriptors(db_file, training_names),
                                         RowMatrixXf(0, dims), faiss_options);
    for (size_t first = 0; first < n; first += kAddChunk) {
      const std::vector<std::string> chunk(db_names.begin() + first,
                                           db_names.begin() + std::min(n, first + kAddChunk));
      const RowMatrixXf rows = LoadDescriptors(db_file, chunk);
      if (rows.cols() != dims) {
        throw FormatError(db_file.path(), "global descriptor of '" + chunk.front() + "' has " +
                                              std::to_string(rows.cols()) + " dimensions, others " +
                                              std::to_string(dims));
      }
      index->Add(rows);
    }
    if (!options.index_file.empty()) index->Write(options.index_file);
    provenance->SetCount("training_rows", static_cast<int64_t>(sample));
  }
  provenance->AddPhaseSeconds("index", timer.Seconds());
  *index_bytes = index->MemoryBytes();
  provenance->SetCount("index_bytes", *index_bytes);
  timer.Restart();
  std::vector<std::vector<Neighbour>> results = index->Search(queries, options.top_k, allowed);
  *search_seconds = timer.Seconds();
  return results;
}

}  // namespace

int RunRetrieve(const RetrieveOptions& options, const nlohmann::json& resolved_options) {
  Provenance provenance("vloc-retrieve", resolved_options);
  WallTimer timer;
  // The kind of features comes from the database file's stamp; both files must agree.
  const H5File db_file(options.database, H5File::Mode::kRead);
  const H5File query_file(options.queries, H5File::Mode::kRead);
  const bool bow = IsBowFile(db_file);
  const FormatId& format = bow ? kBowFeaturesFormat : kGlobalFeaturesFormat;
  if (bow && !options.faiss.empty())
    throw UsageError("--faiss indexes global descriptors; BoW features use the inverted file");
  db_file.CheckFormatStamp(format);
  if (IsBowFile(query_file) != bow) {
    throw Error(options.queries.string() + " and " + options.database.string() +
                " are different kinds of features (BoW vs global descriptors)");
  }
  query_file.CheckFormatStamp(format);
  const std::vector<std::string> db_names =
      bow ? ListBowFeatureImages(db_file) : ListGlobalDescriptorImages(db_file);
  const std::vector<std::string> query_names =
      SelectShard(bow ? ListBowFeatureImages(query_file) : ListGlobalDescriptorImages(query_file),
                  options.shard);
  if (db_names.empty()) throw Error(options.database.string() + ": no database descriptors");
  RowMatrixXf db, queries;
  std::vector<BowFeatures> db_bow, query_bow;
  const Precision precision = ParsePrecision(options.precision);
  const bool compact = !bow && precision != Precision::kFloat32;
  std::unique_ptr<DescriptorStore> store;
  if (bow) {
    if (BowWords(db_file) != BowWords(query_file)) {
      throw Error(options.queries.string() + " was made with a vocabulary of " +
                  std::to_string(BowWords(query_file)) + " words, the database with " +
                  std::to_string(BowWords(db_file)));
    }
    db_bow = LoadBow(db_file, db_names);
    query_bow = LoadBow(query_file, query_names);
  } else if (compact) {
    store = std::make_unique<DescriptorStore>(LoadStore(db_file, db_names, precision));
    queries = query_names.empty() ? RowMatrixXf(0, store->dims())
                                  : LoadDescriptors(query_file, query_names);
  } else {
    if (options.faiss.empty()) db = LoadDescriptors(db_file, db_names);  // FAISS streams it
    queries =
        query_names.empty() ? RowMatrixXf(0, db.cols()) : LoadDescriptors(query_file, query_names);
  }
  provenance.AddPhaseSeconds("load", timer.Seconds());

  std::optional<GpsPrior> prior;
  std::function<bool(int, int)> allowed;
  if (options.gps_radius_m > 0) {
    prior = MakeGpsPrior(options, db_names, query_names);
    allowed = [&prior](int q, int i) { return prior->Allowed(q, i); };
  }
  timer.Restart();
  std::vector<std::vector<Neighbour>> results;
  double search_seconds = 0;
  int64_t database_bytes = static_cast<int64_t>(db.size() * sizeof(float));
  if (compact) {
    database_bytes = store->MemoryBytes();
    results = SearchTopK(*store, queries, options.top_k, allowed);
    search_seconds = timer.Seconds();
  } else if (bow) {
    const InvertedFile file(static_cast<int>(BowWords(db_file)), db_bow, options.bow);
    db_bow.clear();
    database_bytes = file.MemoryBytes();
    provenance.AddPhaseSeconds("index", timer.Seconds());
    provenance.SetCount("postings", file.postings());
    timer.Restart();
    results.resize(query_bow.size());
    for (size_t q = 0; q < query_bow.size(); ++q) {
      std::function<bool(int)> allowed_q;
      if (allowed) allowed_q = [&allowed, q](int i) { return allowed(static_cast<int>(q), i); };
      results[q] = file.Search(query_bow[q], options.top_k, allowed_q);
    }
    search_seconds = timer.Seconds();
  } else if (options.faiss.empty()) {
    results = SearchTopK(db, queries, options.top_k, allowed);
    search_seconds = timer.Seconds();
  } else {
    results = SearchFaiss(options, db_file, db_names, queries, allowed, &provenance,
                          &search_seconds, &database_bytes);
  }
  std::vector<RetrievalPair> pairs;
  int empty = 0;
  for (size_t q = 0; q < query_names.size(); ++q) {
    if (results[q].empty()) ++empty;
    for (const Neighbour& n : results[q])
      pairs.push_back({query_names[q], db_names[n.index], n.score});
  }
  if (empty > 0)
    VLOC_LOG(Warning) << empty
                      << " queries have an empty shortlist (no database image within the prior)";
  const fs::path output = ShardedPath(options.output.string(), options.shard);
  WritePairs(output, pairs, options.pairs_format);
  provenance.AddInput(options.database);
  provenance.AddInput(options.queries);
  provenance.AddOutput(output);
  provenance.SetCount("queries", static_cast<int64_t>(query_names.size()));
  provenance.SetCount("database_images", static_cast<int64_t>(db_names.size()));
  provenance.SetCount("empty_shortlists", empty);
  provenance.SetCount("queries_without_prior", prior ? prior->without_prior : 0);
  provenance.SetCount("database_bytes", database_bytes);
  provenance.AddPhaseSeconds("search", search_seconds);
  provenance.SetNote("ms_per_query",
                     query_names.empty() ? 0.0 : 1000 * search_seconds / query_names.size());
  provenance.WriteFor(output);
  VLOC_LOG(Info) << query_names.size() << " queries against " << db_names.size() << " images: "
                 << (query_names.empty() ? 0.0 : 1000 * search_seconds / query_names.size())
                 << " ms per query";
  return kExitOk;
}

}  // namespace vloc
