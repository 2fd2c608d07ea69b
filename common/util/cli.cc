#include "common/util/cli.h"

#include <cstdio>
#include <exception>
#include <filesystem>
#include <utility>
#include <vector>

#include "common/util/error.h"
#include "common/util/logging.h"
#include "common/util/signals.h"
#include "common/util/version.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

std::vector<std::string>& MutableStageCommandLine() {
  static std::vector<std::string> command_line;
  return command_line;
}

// CLI11 reports an unknown preset key as "INI was not able to parse <key>"; say which file,
// which key, and which keys the stage knows.
std::string UnknownConfigKeyMessage(const CLI::App& app, const std::string& what) {
  const std::string prefix = "INI was not able to parse ";
  if (what.rfind(prefix, 0) != 0) return what;
  std::string known;
  for (const CLI::Option* option : app.get_options()) {
    if (option->get_lnames().empty() || !option->get_configurable()) continue;
    const std::string& name = option->get_lnames().front();
    if (name == "help" || name == "help-all" || name == "version" || name == "config") continue;
    known += (known.empty() ? "" : ", ") + name;
  }
  std::string file = "--config";
  if (const CLI::Option* config = app.get_config_ptr(); config != nullptr && config->count() > 0) {
    file = config->as<std::string>();
  }
  return file + ": unknown key '" + what.substr(prefix.size()) + "' (known keys: " + known + ")";
}

// The long names of the options through which stages write; every other option naming an
// existing path is an input.
bool IsOutputOption(const std::string& name) {
  for (const char* o : {"output", "details", "matches", "sr-poses", "nn-poses", "poses", "pictures",
                        "match-pictures", "output-dir", "json", "write-geo-origin"}) {
    if (name == o) return true;
  }
  return false;
}

fs::path Resolved(const std::string& value) {
  std::error_code ec;
  fs::path p = fs::weakly_canonical(fs::absolute(value, ec), ec);
  return ec ? fs::path(value) : p;
}

// Refuses a command line whose output would overwrite one of its inputs (the shortlist, the
// model, a file of the dataset): the stage would destroy what it reads and exit 0.
void CheckOutputsAreNotInputs(const CLI::App& app) {
  std::vector<std::pair<std::string, fs::path>> inputs, outputs;
  std::vector<fs::path> datasets;
  for (const CLI::Option* option : app.get_options()) {
    if (option->get_lnames().empty() || option->get_items_expected_max() == 0) continue;
    const std::string name = option->get_lnames().front();
    if (name == "config") continue;
    for (std::string value : option->reduced_results()) {
      if (value.empty()) continue;
      if (IsOutputOption(name)) {
        outputs.emplace_back(name, Resolved(value));
        continue;
      }
      // "NAME=path" (vloc-evaluate's methods) names the path after '='.
      if (const size_t eq = value.find('='); eq != std::string::npos && !fs::exists(value))
        value = value.substr(eq + 1);
      std::error_code ec;
      if (!fs::exists(value, ec)) continue;
      inputs.emplace_back(name, Resolved(value));
      if (name == "dataset") datasets.push_back(inputs.back().second);
    }
  }
  for (const auto& [out_name, out] : outputs) {
    for (const auto& [in_name, in] : inputs) {
      if (out == in) {
        throw UsageError("--" + out_name + " " + out.string() + " is also the input --" + in_name +
                         ": writing it would destroy what the stage reads");
      }
    }
    for (const fs::path& dataset : datasets) {
      for (const char* part : {"mapping", "query", "geo_origin.json"}) {
        const std::string inside = (dataset / part).string();
        if (out.string() == inside || out.string().rfind(inside + "/", 0) == 0) {
          throw UsageError("--" + out_name + " " + out.string() + " would write into the dataset " +
                           dataset.string());
        }
      }
    }
  }
}

}  // namespace

const std::vector<std::string>& StageCommandLine() { return MutableStageCommandLine(); }

std::string VersionString() {
  return std::string("vloc ") + VLOC_VERSION + " (" + VLOC_GIT_COMMIT + ")";
}

std::unique_ptr<CLI::App> MakeStageApp(const std::string& name, const std::string& description) {
  auto app = std::make_unique<CLI::App>(description, name);
  app->set_version_flag("--version", VersionString());
  app->set_config("--config", "", "TOML preset (configs/); keys are long flag names");
  app->allow_config_extras(CLI::config_extras_mode::error);
  app->add_option_function<std::string>(
         "--log-level", [](const std::string& level) { SetLogLevel(ParseLogLevel(level)); },
         "debug | info | warning | error (default: info, or $VLOC_LOG_LEVEL)")
      ->check(CLI::IsMember({"debug", "info", "warning", "error"}));
  app->get_formatter()->column_width(34);
  return app;
}

int RunStage(CLI::App& app, int argc, char** argv, const std::function<int()>& run) {
  const std::string name = app.get_name();
  SetLogToolName(name);
  MutableStageCommandLine().assign(argv, argv + argc);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e) == 0 ? kExitOk : kExitUsageError;
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e) == 0 ? kExitOk : kExitUsageError;
  } catch (const CLI::CallForVersion& e) {
    app.exit(e);
    return kExitOk;
  } catch (const CLI::ConfigError& e) {
    std::fprintf(stderr, "%s: error: %s\n", name.c_str(),
                 UnknownConfigKeyMessage(app, e.what()).c_str());
    return kExitUsageError;
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "%s: error: %s (see --help)\n", name.c_str(), e.what());
    return kExitUsageError;
  } catch (const UsageError& e) {  // thrown by option callbacks such as --log-level
    std::fprintf(stderr, "%s: error: %s\n", name.c_str(), e.what());
    return kExitUsageError;
  }
  try {
    CheckOutputsAreNotInputs(app);
    return run();
  } catch (const Interrupted& e) {
    std::fprintf(stderr, "%s: stopped: %s\n", name.c_str(), e.what());
    return 128 + e.signal();
  } catch (const UsageError& e) {
    std::fprintf(stderr, "%s: error: %s\n", name.c_str(), e.what());
    return kExitUsageError;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", name.c_str(), e.what());
    return kExitRuntimeError;
  }
}

nlohmann::json ResolvedOptions(const CLI::App& app) {
  nlohmann::json options = nlohmann::json::object();
  for (const CLI::Option* option : app.get_options()) {
    if (option->get_lnames().empty()) continue;
    const std::string name = option->get_lnames().front();
    if (name == "help" || name == "help-all" || name == "version" || name == "config") continue;
    if (option->get_items_expected_max() == 0) {  // a flag: all vloc flags default to off
      options[name] = option->count() > 0;
      continue;
    }
    std::vector<std::string> values = option->reduced_results();
    if (values.empty() && !option->get_default_str().empty()) {
      values.push_back(option->get_default_str());
    }
    if (values.empty()) {
      options[name] = nullptr;
    } else if (values.size() == 1 && option->get_items_expected_max() <= 1) {
      options[name] = values.front();
    } else {
      options[name] = values;
    }
  }
  return options;
}

void AddShardOption(CLI::App& app, Shard* shard) {
  app.add_option_function<std::string>(
         "--shard", [shard](const std::string& text) { *shard = Shard::Parse(text); },
         "process shard K of N of the sorted work list (0-based), e.g. 3/8")
      ->default_str("0/1");
}

}  // namespace vloc
