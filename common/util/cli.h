#pragma once
// The stage skeleton every binary copies (see stages/dataset_info/ for the reference):
//
//   struct FooOptions { ...fields with defaults and a comment each...; void Check() const; };
//   void AddFooOptions(CLI::App& app, FooOptions* options);   // one flag per field
//   int RunFoo(const FooOptions& options, const nlohmann::json& resolved_options);
//
//   int main(int argc, char** argv) {
//     vloc::FooOptions options;
//     auto app = vloc::MakeStageApp("vloc-foo", "What foo does.");
//     vloc::AddFooOptions(*app, &options);
//     return vloc::RunStage(*app, argc, argv, [&] {
//       options.Check();
//       return vloc::RunFoo(options, vloc::ResolvedOptions(*app));
//     });
//   }
//
// Every stage gets --log-level, --version and --config FILE (a TOML preset from configs/ whose
// keys are the long flag names; flags on the command line win). A key that names no flag of the
// stage is a usage error listing the known keys, so a typo in a preset cannot pass silently.

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/util/names.h"
#include "common/util/shard.h"

namespace vloc {

std::unique_ptr<CLI::App> MakeStageApp(const std::string& name, const std::string& description);

// Parses the command line, then calls `run`. Maps the outcome to the exit codes of error.h:
// --help/--version -> 0; parse errors and UsageError -> 2; Error and other exceptions -> 1,
// each with one line "<name>: error: <what>" on stderr; Interrupted (signals.h) -> 128 + signal
// with "<name>: stopped: <what>".
int RunStage(CLI::App& app, int argc, char** argv, const std::function<int()>& run);

// Every option's resolved value (command line, config file or default) keyed by its long
// name, for provenance sidecars. Help, version and config flags are left out.
nlohmann::json ResolvedOptions(const CLI::App& app);

// The argv of the running stage as RunStage received it (empty outside RunStage), for provenance.
const std::vector<std::string>& StageCommandLine();

// Adds `--shard K/N` bound to `shard`.
void AddShardOption(CLI::App& app, Shard* shard);

// `flag` bound to `target` through `table`; the current value is the default shown.
template <typename E>
CLI::Option* AddNamedOption(CLI::App& app, const std::string& flag, E* target,
                            const NameTable<E>& table, const std::string& help) {
  return app
      .add_option_function<std::string>(
          flag, [target, table, flag](const std::string& v) { *target = FromName(table, v, flag); },
          help + ": " + JoinNames(table))
      ->default_str(NameOf(table, *target));
}

// "vloc <version> (<commit>)".
std::string VersionString();

}  // namespace vloc
