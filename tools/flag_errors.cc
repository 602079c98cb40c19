#include "flag_errors.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <regex>
#include <utility>
#include <vector>

#include "hdrslam/util/error.h"
#include "hdrslam/util/input_file.h"

namespace hdrslam {
namespace {

// Every option of `app` and of its subcommands, recursively.
std::vector<CLI::Option*> AllOptions(CLI::App& app) {
  std::vector<CLI::Option*> options = app.get_options([](const CLI::Option*) { return true; });
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) {
    const std::vector<CLI::Option*> more = AllOptions(*sub);
    options.insert(options.end(), more.begin(), more.end());
  }
  return options;
}

}  // namespace

// The checks every flag shares, added by type: CLI11's PositiveNumber and Range let NaN through, and a float
// variable silently takes 1e308 as inf; an empty path or name ("-o ''") is never meant.
void AddSharedChecks(CLI::App& app) {
  const CLI::Validator finite(
      [](std::string& text) {
        double value = 0.0;
        if (!CLI::detail::lexical_cast(text, value)) return std::string();  // CLI11 reports non-numbers itself
        if (!std::isfinite(value) || std::abs(value) > FLT_MAX)
          return "'" + text + "' is not a finite number within +-3.4e38";
        return std::string();
      },
      "");
  const CLI::Validator not_empty(
      [](std::string& text) { return text.empty() ? std::string("an empty value is not allowed") : std::string(); },
      "");
  // Added in front of the tool's own checks, whose messages on these values are worse (CLI::NonNegativeNumber
  // prints inf as "not in range 0 to 1797...", CLI::ExistingFile an empty path as "File does not exist: ").
  const auto check_first = [](CLI::Option* option, const CLI::Validator& validator) {
    option->check(validator);
    int count = 0;
    try {
      while (option->get_validator(count)) ++count;
    } catch (const CLI::OptionNotFound&) {
    }
    for (int i = count - 1; i > 0; --i) std::swap(*option->get_validator(i), *option->get_validator(i - 1));
  };
  for (CLI::Option* option : AllOptions(app)) {
    const std::string type = option->get_type_name();
    if (type.rfind("FLOAT", 0) == 0) check_first(option, finite);
    if (type.rfind("TEXT", 0) == 0) check_first(option, not_empty);
  }
}

std::map<CLI::Option*, std::string> CaptureDefaults(CLI::App& app) {
  std::map<CLI::Option*, std::string> defaults;
  for (CLI::Option* option : AllOptions(app)) {
    const std::string shown = option->get_default_str();  // what --help prints stays as the tool set it
    option->capture_default_str();
    if (!option->get_default_str().empty()) defaults[option] = option->get_default_str();
    option->default_str(shown);
  }
  return defaults;
}

namespace {

// The library's options messages begin with the struct and field (util/check_options.h):
// "TrackingOptions.max_translation_m = nan must be > 0", "PreprocessOptions.max_depth_m = 1 must be >
// min_depth_m = 5", "SurfelFilter.box: need ...", "ExportOptions: no output asked for". WithoutFieldName keeps
// the reason ("must be > 0"), for when one flag explains the error; WithoutStructName keeps the field as well
// ("max_depth_m = 1 must be > min_depth_m = 5"), for when several flags do.
std::string StripPrefix(const std::string& message, const std::regex& prefix) {
  const std::string rest = std::regex_replace(message, prefix, "", std::regex_constants::format_first_only);
  return rest.empty() ? message : rest;
}
std::string WithoutFieldName(const std::string& message) {
  static const std::regex prefix(
      R"(^(?:[A-Z]\w*(?:(?:Options|Filter)(?:\.[\w\[\]]+)*|(?:\.[\w\[\]]+)+)(?: = \S+)?(?::\s*|\s+)|[a-z][a-z ]*:\s*))"
      R"((?:[a-z]+_[a-z_]*(?: = \S+)? (?=must))?)");
  return StripPrefix(message, prefix);
}
std::string WithoutStructName(const std::string& message) {
  static const std::regex prefix(R"(^(?:[A-Z]\w*(?:Options|Filter):\s*|[A-Z]\w*\.|[a-z][a-z ]*:\s*))");
  return StripPrefix(message, prefix);
}

// Where the option first appears in argv and under which of its names ("-o" or "--output"); {argc, long name}
// when it is not there (a config file, a positional argument).
std::pair<int, std::string> TypedName(const CLI::Option& option, int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    const std::string token = argv[i];
    for (const std::string& name : option.get_snames())
      if (token.rfind("-" + name, 0) == 0 && token.size() >= 2 && token[1] != '-') return {i, "-" + name};
    for (const std::string& name : option.get_lnames())
      if (token == "--" + name || token.rfind("--" + name + "=", 0) == 0) return {i, "--" + name};
  }
  return {argc, option.get_name()};
}

// A flag's value as a message shows it: cut, escaped (util/error.h), quoted when empty or holding spaces.
std::string ShownValue(const std::string& value) {
  const std::string shown = Excerpt(value);
  return shown.empty() || shown.find(' ') != std::string::npos ? "'" + shown + "'" : shown;
}

}  // namespace

std::string CheckOptions(CLI::App& app, const std::map<CLI::Option*, std::string>& defaults, int argc, char** argv,
                         const std::function<void()>& check_options) {
  try {
    check_options();
    return "";
  } catch (const Error& e) {
    const std::string original = e.what();
    std::vector<CLI::Option*> given;  // in command-line order, then config-file values
    for (CLI::Option* option : AllOptions(app))
      if (option->count() > 0) given.push_back(option);
    std::stable_sort(given.begin(), given.end(), [&](CLI::Option* a, CLI::Option* b) {
      return TypedName(*a, argc, argv).first < TypedName(*b, argc, argv).first;
    });
    const auto shown = [&](const CLI::Option& option) {
      std::string flag = TypedName(option, argc, argv).second;
      for (const std::string& value : option.results()) flag += " " + ShownValue(value);
      return flag;
    };
    // A flag explains the error when setting it back to its default makes that error go away.
    std::vector<std::string> explaining;
    for (CLI::Option* option : given) {
      if (!defaults.count(option)) continue;
      const CLI::results_t typed = option->results();
      bool explains = false;
      try {
        option->clear();
        option->add_result(defaults.at(option));
        option->run_callback();
        try {
          check_options();
          explains = true;
        } catch (const Error& other) {
          explains = other.what() != original;
        }
      } catch (const CLI::Error&) {  // the default does not pass the flag's own checks: no conclusion
      }
      option->clear();
      for (const std::string& value : typed) option->add_result(value);
      option->run_callback();
      if (explains) explaining.push_back(shown(*option));
    }
    // A flag without a default to set back (an empty list: --box, --up) is found by the field's name instead:
    // "SurfelFilter.box: ..." is --box, "TrackingOptions.max_translation_m ..." --max-translation.
    static const std::regex field_name(R"(^(?:[A-Z]\w*\.|[a-z][a-z ]*: )([a-z_]+))");
    static const std::regex unit(R"(_(?:m|deg|ms|s|px|hz|frames)$)");
    std::smatch match;
    if (explaining.empty() && std::regex_search(original, match, field_name)) {
      std::string name = std::regex_replace(match[1].str(), unit, "");
      std::replace(name.begin(), name.end(), '_', '-');
      for (CLI::Option* option : given) {
        const std::vector<std::string>& names = option->get_lnames();
        if (std::find(names.begin(), names.end(), name) == names.end()) continue;
        explaining.push_back(shown(*option));
        break;
      }
    }
    if (explaining.size() == 1) return explaining[0] + ": " + WithoutFieldName(original);
    if (explaining.size() > 1) {
      std::string flags;
      for (const std::string& flag : explaining) flags += (flags.empty() ? "" : ", ") + flag;
      return flags + ": " + WithoutStructName(original);
    }
    check_options();  // restores the state of the first call and rethrows its error
    throw;
  }
}

}  // namespace hdrslam
