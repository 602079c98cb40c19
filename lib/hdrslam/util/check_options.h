// Options checks, one line per bound, one message shape (COLMAP's CHECK_OPTION_*):
//   HDRSLAM_CHECK_OPTION_GT(FusionOptions, max_radius_m, 0)  ->  "FusionOptions.max_radius_m = -1 must be > 0"
//   HDRSLAM_CHECK_OPTION_IN(KlgOptions, width, 1, 16384)     ->  "KlgOptions.width = 0 must lie in [1, 16384]"
// The tools map such a message back to the flag that set the field (tools/tool_common.cc), so every options
// message starts "Struct.field = VALUE"; a check that is not a simple bound keeps HDRSLAM_CHECK with that prefix.
//
// Inside a member Check() the field is named directly. A bound that names another field (a snake_case
// identifier) is shown with its value: "must be >= min_exposure_ms = 2". An optional last argument is a short
// reason, shown in parentheses: HDRSLAM_CHECK_OPTION_GE(FusionOptions, num_threads, 0, "0 = all cores").
//
// The comparisons are written as !(field OP bound), so NaN always fails. The plain forms let +-inf through where
// the comparison holds (an upper limit of inf means "no limit"); the FINITE_ forms reject it as well, and so do
// the ranges, whose bounds are finite.
#pragma once

#include <cctype>
#include <cmath>
#include <string>
#include <string_view>

#include "hdrslam/util/error.h"

namespace hdrslam::internal {

// The bound as the message shows it: "0.5", or "min_exposure_ms = 2" when its text names a field (a snake_case
// name; literals such as "-1" and constants such as "kNearM" show their value only).
inline std::string OptionBoundText(std::string_view text, const std::string& value) {
  const bool names_field = !text.empty() && (std::islower(static_cast<unsigned char>(text[0])) || text[0] == '_') &&
                           text.find_first_not_of("abcdefghijklmnopqrstuvwxyz0123456789_.") == std::string_view::npos;
  return names_field ? fmt::format("{} = {}", text, value) : value;
}

// Throws Error("NAME = VALUE REQUIREMENT (REASON)"), the parentheses only with a reason.
[[noreturn]] inline void ThrowOptionError(std::string_view name, const std::string& value,
                                          const std::string& requirement, std::string_view reason = {}) {
  if (reason.empty()) throw Error(fmt::format("{} = {} {}", name, value, requirement));
  throw Error(fmt::format("{} = {} {} ({})", name, value, requirement, reason));
}

}  // namespace hdrslam::internal

#define HDRSLAM_OPTION_BOUND_(bound) ::hdrslam::internal::OptionBoundText(#bound, fmt::format("{}", (bound)))

#define HDRSLAM_CHECK_OPTION_CMP_(ok, Struct, field, requirement, ...)                      \
  do {                                                                                      \
    if (!(ok))                                                                              \
      ::hdrslam::internal::ThrowOptionError(#Struct "." #field, fmt::format("{}", (field)), \
                                            requirement __VA_OPT__(, ) __VA_ARGS__);        \
  } while (false)

#define HDRSLAM_CHECK_OPTION_OP_(Struct, field, op, bound, ...)                                                 \
  HDRSLAM_CHECK_OPTION_CMP_((field)op(bound), Struct, field, "must be " #op " " + HDRSLAM_OPTION_BOUND_(bound), \
                            __VA_ARGS__)
#define HDRSLAM_CHECK_OPTION_FINITE_OP_(Struct, field, op, bound, ...)               \
  HDRSLAM_CHECK_OPTION_CMP_(std::isfinite(field) && (field)op(bound), Struct, field, \
                            "must be " #op " " + HDRSLAM_OPTION_BOUND_(bound), __VA_ARGS__)

// field > bound, field >= bound, field < bound, field <= bound.
#define HDRSLAM_CHECK_OPTION_GT(Struct, field, bound, ...) \
  HDRSLAM_CHECK_OPTION_OP_(Struct, field, >, bound, __VA_ARGS__)
#define HDRSLAM_CHECK_OPTION_GE(Struct, field, bound, ...) \
  HDRSLAM_CHECK_OPTION_OP_(Struct, field, >=, bound, __VA_ARGS__)
#define HDRSLAM_CHECK_OPTION_LT(Struct, field, bound, ...) \
  HDRSLAM_CHECK_OPTION_OP_(Struct, field, <, bound, __VA_ARGS__)
#define HDRSLAM_CHECK_OPTION_LE(Struct, field, bound, ...) \
  HDRSLAM_CHECK_OPTION_OP_(Struct, field, <=, bound, __VA_ARGS__)

// The same, and the field finite (for floating-point fields without an upper bound).
#define HDRSLAM_CHECK_OPTION_FINITE_GT(Struct, field, bound, ...) \
  HDRSLAM_CHECK_OPTION_FINITE_OP_(Struct, field, >, bound, __VA_ARGS__)
#define HDRSLAM_CHECK_OPTION_FINITE_GE(Struct, field, bound, ...) \
  HDRSLAM_CHECK_OPTION_FINITE_OP_(Struct, field, >=, bound, __VA_ARGS__)

// The field finite: "Struct.field = nan must be finite".
#define HDRSLAM_CHECK_OPTION_FINITE(Struct, field, ...) \
  HDRSLAM_CHECK_OPTION_CMP_(std::isfinite(field), Struct, field, "must be finite", __VA_ARGS__)

#define HDRSLAM_CHECK_OPTION_RANGE_(Struct, field, lo_op, lo, open, hi_op, hi, close, ...) \
  HDRSLAM_CHECK_OPTION_CMP_(                                                               \
      (field)lo_op(lo) && (field)hi_op(hi), Struct, field,                                 \
      "must lie in " open + HDRSLAM_OPTION_BOUND_(lo) + ", " + HDRSLAM_OPTION_BOUND_(hi) + close, __VA_ARGS__)

// lo <= field <= hi: "must lie in [lo, hi]"; the other forms open one end or both.
#define HDRSLAM_CHECK_OPTION_IN(Struct, field, lo, hi, ...) \
  HDRSLAM_CHECK_OPTION_RANGE_(Struct, field, >=, lo, "[", <=, hi, "]", __VA_ARGS__)
#define HDRSLAM_CHECK_OPTION_IN_OPEN(Struct, field, lo, hi, ...) \
  HDRSLAM_CHECK_OPTION_RANGE_(Struct, field, >, lo, "(", <, hi, ")", __VA_ARGS__)
#define HDRSLAM_CHECK_OPTION_IN_OPEN_CLOSED(Struct, field, lo, hi, ...) \
  HDRSLAM_CHECK_OPTION_RANGE_(Struct, field, >, lo, "(", <=, hi, "]", __VA_ARGS__)
#define HDRSLAM_CHECK_OPTION_IN_CLOSED_OPEN(Struct, field, lo, hi, ...) \
  HDRSLAM_CHECK_OPTION_RANGE_(Struct, field, >=, lo, "[", <, hi, ")", __VA_ARGS__)
