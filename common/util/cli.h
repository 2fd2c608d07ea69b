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

#include "common/util/error.h"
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

// Modes are types: an option whose values are names (--variant, --engine, ...) is parsed once,
// at the option boundary, into an enum; its accepted names are listed in --help and in the
// error for any other name, and provenance records the name.
template <typename E>
using NameTable = std::vector<std::pair<std::string, E>>;

// "a | b | c".
template <typename E>
std::string JoinNames(const NameTable<E>& table) {
  std::string out;
  for (const auto& [name, value] : table) out += (out.empty() ? "" : " | ") + name;
  return out;
}

// The value named `name`; throws UsageError "<what> must be a | b | c, not 'name'".
template <typename E>
E FromName(const NameTable<E>& table, const std::string& name, const std::string& what) {
  for (const auto& [n, value] : table)
    if (n == name) return value;
  throw UsageError(what + " must be " + JoinNames(table) + ", not '" + name + "'");
}

// The name of `value` (every value of E is in its table).
template <typename E>
const std::string& NameOf(const NameTable<E>& table, E value) {
  for (const auto& [n, v] : table)
    if (v == value) return n;
  throw Error("a value without a name in its table");
}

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
