#pragma once
// Modes are types: an option whose values are names (--variant, --engine, --geometry, ...) is
// parsed once, at the option boundary, into an enum through the enum's NameTable; the accepted
// names are listed in --help (AddNamedOption, cli.h) and in the error for any other name, and
// provenance records the name.

#include <string>
#include <utility>
#include <vector>

#include "common/util/error.h"

namespace vloc {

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

}  // namespace vloc
