// An enum's names as one table: ToName and FromName read the same {value, "name"} pairs, so that a name added to
// the table is both printed and accepted, and an unknown name's error lists the accepted ones.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>
#include <utility>

#include <spdlog/fmt/fmt.h>

#include "hdrslam/util/error.h"

namespace hdrslam {

template <typename Enum>
using EnumName = std::pair<Enum, const char*>;

// How FromName's error lists the accepted names: "(" lead name1 separator name2 ... ")".
struct NameList {
  const char* lead = "expected one of: ";
  const char* separator = ", ";
};

// The name of `value` in `table`, or `unknown` when the table lacks it.
template <typename Enum, std::size_t N>
constexpr const char* ToName(Enum value, const EnumName<Enum> (&table)[N], const char* unknown = "?") {
  for (const auto& [v, name] : table)
    if (v == value) return name;
  return unknown;
}

// The value named `name` in `table`; else throws hdrslam::Error "unknown WHAT 'NAME' (expected one of: a, b)".
template <typename Enum, std::size_t N>
Enum FromName(std::string_view name, const EnumName<Enum> (&table)[N], std::string_view what, NameList list = {}) {
  std::string names;
  for (const auto& [value, n] : table) {
    if (name == n) return value;
    names += (names.empty() ? "" : list.separator) + std::string(n);
  }
  throw Error(fmt::format("unknown {} '{}' ({}{})", what, name, list.lead, names));
}

}  // namespace hdrslam
