#include "common/eval/pose_eval.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <sstream>

#include "common/util/error.h"
#include "common/util/text.h"

namespace vloc {

namespace {

std::string Short(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

}  // namespace

std::string ThresholdPair::Label() const { return Short(meters) + " m, " + Short(degrees) + "°"; }

std::vector<ThresholdPair> ParseThresholds(const std::string& spec) {
  if (spec == "outdoor") return {{5, 5}, {10, 5}, {15, 10}, {20, 10}, {25, 20}, {30, 20}};
  if (spec == "indoor") return {{0.25, 10}, {0.5, 10}, {1.0, 10}};
  if (spec == "ltvl") return {{0.25, 2}, {0.5, 5}, {5, 10}};
  std::vector<ThresholdPair> out;
  std::stringstream items(spec);
  std::string item;
  while (std::getline(items, item, ';')) {
    const std::vector<std::string> f = SplitCsv(item);
    ThresholdPair t;
    bool ok = f.size() == 2;
    if (ok) {
      try {
        size_t used0 = 0, used1 = 0;
        t.meters = std::stod(f[0], &used0);
        t.degrees = std::stod(f[1], &used1);
        ok = used0 == f[0].size() && used1 == f[1].size() && t.meters > 0 && t.degrees > 0;
      } catch (const std::exception&) {
        ok = false;
      }
    }
    if (!ok) {
      throw UsageError("bad threshold '" + item +
                       "': expected outdoor, indoor, ltvl or \"M,DEG;M,DEG;...\" with positive "
                       "values");
    }
    out.push_back(t);
  }
  if (out.empty()) throw UsageError("no thresholds given");
  return out;
}

std::vector<QueryError> ComputeErrors(const std::vector<NamedPose>& reference,
                                      const std::vector<NamedPose>& estimates, bool position_2d,
                                      int* unknown, int* matched_by_suffix) {
  // Reference names, and every trailing part of them after a '/', for the estimates whose
  // names are bare file names or camera/file (hloc's and LTVL's submissions).
  std::set<std::string> reference_names;
  std::map<std::string, std::vector<std::string>> by_suffix;
  for (const NamedPose& ref : reference) {
    if (!reference_names.insert(ref.name).second)
      throw Error("reference pose '" + ref.name + "' appears twice");
    for (size_t slash = ref.name.find('/'); slash != std::string::npos;
         slash = ref.name.find('/', slash + 1))
      by_suffix[ref.name.substr(slash + 1)].push_back(ref.name);
  }
  std::map<std::string, const Rigid3d*> est;
  int unknown_names = 0, suffix_names = 0;
  for (const NamedPose& p : estimates) {
    std::string name = p.name;
    if (!reference_names.count(name)) {
      auto found = by_suffix.find(name);
      if (found == by_suffix.end()) {
        ++unknown_names;
        continue;
      }
      if (found->second.size() > 1) {
        throw Error("estimate '" + name + "' is the file name of " +
                    std::to_string(found->second.size()) + " reference queries ('" +
                    found->second[0] + "', '" + found->second[1] +
                    "', ...): the names are ambiguous; give full dataset paths");
      }
      name = found->second[0];
      ++suffix_names;
    }
    if (!est.emplace(name, &p.cam_from_world).second)
      throw Error("estimate '" + name + "' appears twice");
  }
  std::vector<QueryError> out;
  for (const NamedPose& ref : reference) {
    QueryError e;
    e.name = ref.name;
    auto it = est.find(ref.name);
    if (it != est.end()) {
      e.localized = true;
      e.estimate = *it->second;
      e.position_3d_m = PositionError(ref.cam_from_world, *it->second);
      e.position_m =
          position_2d ? PositionError2d(ref.cam_from_world, *it->second) : e.position_3d_m;
      e.rotation_deg = RotationErrorDeg(ref.cam_from_world, *it->second);
      if (!std::isfinite(e.position_m) || !std::isfinite(e.rotation_deg)) {
        throw Error("estimate '" + ref.name + "' is not a finite pose");
      }
    }
    out.push_back(e);
  }
  if (unknown != nullptr) *unknown = unknown_names;
  if (matched_by_suffix != nullptr) *matched_by_suffix = suffix_names;
  return out;
}

double Recall(const std::vector<QueryError>& errors, const ThresholdPair& t) {
  if (errors.empty()) return 0;
  size_t n = 0;
  for (const QueryError& e : errors)
    if (e.position_m <= t.meters && e.rotation_deg <= t.degrees) ++n;
  return static_cast<double>(n) / static_cast<double>(errors.size());
}

double Quantile(std::vector<double> values, double q) {
  if (values.empty()) return NAN;
  std::sort(values.begin(), values.end());
  const double h = q * static_cast<double>(values.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(h));
  const size_t hi = std::min(lo + 1, values.size() - 1);
  const double frac = h - static_cast<double>(lo);
  if (frac == 0 || std::isinf(values[lo])) return values[lo];
  if (std::isinf(values[hi])) return values[hi];
  return values[lo] + frac * (values[hi] - values[lo]);
}

std::vector<const QueryError*> ChooseExamples(const std::vector<QueryError>& errors, int n) {
  std::vector<const QueryError*> sorted, chosen;
  const QueryError* failure = nullptr;
  for (const QueryError& e : errors) {
    if (e.localized)
      sorted.push_back(&e);
    else if (!failure)
      failure = &e;
  }
  std::sort(sorted.begin(), sorted.end(),
            [](const QueryError* a, const QueryError* b) { return a->position_m < b->position_m; });
  for (int k = 0; k < n && !sorted.empty(); ++k) {
    const size_t i = n == 1 ? sorted.size() / 2 : (sorted.size() - 1) * k / (n - 1);
    if (std::find(chosen.begin(), chosen.end(), sorted[i]) == chosen.end())
      chosen.push_back(sorted[i]);
  }
  if (failure && n > 0) chosen.push_back(failure);
  return chosen;
}

}  // namespace vloc
