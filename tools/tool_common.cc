#include "tool_common.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <regex>

#include <spdlog/spdlog.h>

#include "hdrslam/util/error.h"
#include "hdrslam/util/input_file.h"
#include "hdrslam/util/interrupt.h"
#include "hdrslam/util/logging.h"
#include "hdrslam/util/parallel.h"
#include "hdrslam/version.h"

namespace hdrslam {
namespace {

// CLI11's TOML/INI reader, with a UTF-8 byte order mark at the start of the file skipped.
class ConfigSkippingBom : public CLI::ConfigTOML {
 public:
  std::vector<CLI::ConfigItem> from_config(std::istream& input) const override {
    char bom[3] = {};
    if (!input.read(bom, 3) || std::string(bom, 3) != "\xEF\xBB\xBF") {
      input.clear();
      input.seekg(0);
    }
    return CLI::ConfigTOML::from_config(input);
  }
};

}  // namespace

void AddCommonOptions(CLI::App& app, ToolContext& context) {
  app.set_version_flag("--version", std::string("hdrslam ") + HDRSLAM_VERSION);
  app.set_config("--config", "", "Read options from a TOML/INI file (keys are the long flag names)");
  app.config_formatter(std::make_shared<ConfigSkippingBom>());
  app.allow_config_extras(false);  // a mistyped key in a config file is a usage error, not silently ignored
  app.fallthrough();  // subcommands created after this accept -v/-q/--config too (CLI11 copies the setting)
  app.add_flag_function(
      "-v,--verbose", [&context](std::int64_t count) { context.verbosity = static_cast<int>(count); },
      "More log output on stderr (-v debug, -vv trace)");
  app.add_flag_function(
      "-q,--quiet", [&context](std::int64_t) { context.verbosity = -1; }, "Only warnings and errors on stderr");
  app.add_option("--threads", context.threads,
                 "Worker threads of the parallel loops and fits (0 = the environment variable HDRSLAM_THREADS if set, "
                 "else all cores; at most 4 x the cores, a larger count is capped with a warning); the outputs are "
                 "the same for any count, only the speed differs")
      ->capture_default_str()->check(CLI::Range(0, 4096));
  app.footer("Exit status: 0 success, 1 failure (bad input, failed fit), 2 usage error, 130/143 interrupted by "
             "SIGINT/SIGTERM (reconstruct: partial outputs written; export: nothing written; capture: Ctrl-C is its "
             "normal stop, 0).");
}

void PrepareOutputDirectory(const std::filesystem::path& directory) {
  std::error_code ec;
  if (std::filesystem::exists(directory, ec) && !std::filesystem::is_directory(directory, ec))
    ThrowFileError(directory, "exists and is not a directory");
  std::filesystem::create_directories(directory, ec);
  if (ec) ThrowFileError(directory, "cannot create the output directory: " + ec.message());
}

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

// Each option's default as a string CLI11 can parse back (captured before parsing; empty where it has none).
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

// The --config file named in argv ("--config F" or "--config=F"), else "".
std::string ConfigInArgv(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    const std::string token = argv[i];
    if (token == "--") break;
    if (token == "--config" && i + 1 < argc) return argv[i + 1];
    if (token.rfind("--config=", 0) == 0) return token.substr(9);
  }
  return "";
}

// CLI11's "INI was not able to parse ITEM" (ITEM: "key", "section.key", or "section.++" for a section no
// subcommand takes) as "CONFIG:LINE: unknown key 'key'" / "unknown section [section]", the line found by
// reading the file again the way CLI11 does (sections in brackets, "key = value", '#' and ';' comments).
std::string UnknownConfigItem(const std::string& config, const std::string& message) {
  const std::string prefix = "INI was not able to parse ";
  if (config.empty() || message.rfind(prefix, 0) != 0) return "";
  std::string item = message.substr(prefix.size()), section, key;
  const bool is_section = item.size() > 3 && item.compare(item.size() - 3, 3, ".++") == 0;
  if (is_section) item.erase(item.size() - 3);
  const std::size_t dot = item.rfind('.');
  if (is_section) section = item;
  else if (dot == std::string::npos) key = item;
  else section = item.substr(0, dot), key = item.substr(dot + 1);
  const auto trim = [](std::string text) {
    const std::size_t begin = text.find_first_not_of(" \t\r"), end = text.find_last_not_of(" \t\r");
    return begin == std::string::npos ? std::string() : text.substr(begin, end - begin + 1);
  };
  std::ifstream in(config, std::ios::binary);
  std::string line, current;
  int line_number = 0, found = 0;
  while (found == 0 && std::getline(in, line)) {
    if (++line_number == 1) StripByteOrderMark(line);
    line = trim(line);
    if (line.empty() || line[0] == '#' || line[0] == ';') continue;
    if (line[0] == '[') {
      current = trim(line.substr(line.find_first_not_of('['), line.find(']') - line.find_first_not_of('[')));
      if (is_section && current == section) found = line_number;
      continue;
    }
    std::string name = trim(line.substr(0, line.find_first_of("=:")));
    if (name.size() >= 2 && (name[0] == '"' || name[0] == '\'') && name.back() == name[0])
      name = name.substr(1, name.size() - 2);
    if (!is_section && current == section && name == key) found = line_number;
  }
  const std::string what = is_section ? "unknown section [" + Excerpt(section) + "]"
                                      : "unknown key '" + Excerpt(item) + "'";
  return FormatLocation(config, found, what + " (keys are the long flag names, without the dashes)");
}

// Runs check_options(); an hdrslam::Error it throws is traced to the flag whose default makes it go away
// ("--flag VALUE: reason", returned) or, when no flag does, rethrown.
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

}  // namespace

int RunTool(CLI::App& app, ToolContext& context, int argc, char** argv, const std::function<int()>& run) {
  return RunTool(app, context, argc, argv, [] {}, run);
}

int RunTool(CLI::App& app, ToolContext& context, int argc, char** argv, const std::function<void()>& check_options,
            const std::function<int()>& run) {
  AddSharedChecks(app);
  const std::map<CLI::Option*, std::string> defaults = CaptureDefaults(app);
  const std::string config = ConfigInArgv(argc, argv);
  try {
    // CLI11 opens the config file while parsing: a FIFO there would block it forever.
    if (!config.empty()) {
      try {
        CheckInputFile(config, "config file");
      } catch (const Error& e) {
        throw CLI::ConfigError(e.what());
      }
    }
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const std::string unknown = dynamic_cast<const CLI::ConfigError*>(&e) ? UnknownConfigItem(config, e.what()) : "";
    const int code = unknown.empty() ? app.exit(e) : app.exit(CLI::ConfigError(unknown));  // help, version or usage
    return code == 0 ? 0 : 2;
  }
  ConfigureLogging(context.verbosity);
  // An unusable HDRSLAM_THREADS is a usage error here (the library silently falls back to all cores).
  if (const char* env = std::getenv("HDRSLAM_THREADS"); env != nullptr && *env != '\0') {
    char* end = nullptr;
    const long value = std::strtol(env, &end, 10);
    if (*end != '\0' || value < 1 || value > 4096) {
      spdlog::error("HDRSLAM_THREADS='{}' must be a whole number of threads in [1, 4096] (or unset)", env);
      return 2;
    }
    if (context.threads == 0 && value > MaxThreadCount())
      spdlog::warn("HDRSLAM_THREADS={} is above the maximum of {} threads (4 x the hardware concurrency); using {}",
                   value, MaxThreadCount(), MaxThreadCount());
  }
  if (SetDefaultThreadCount(context.threads) < context.threads)
    spdlog::warn("--threads {} is above the maximum of {} threads (4 x the hardware concurrency); using {}",
                 context.threads, MaxThreadCount(), MaxThreadCount());
  try {
    if (const std::string usage = CheckOptions(app, defaults, argc, argv, check_options); !usage.empty()) {
      spdlog::error("{}", usage);
      return 2;
    }
    return run();
  } catch (const CLI::Error& e) {  // a usage error only found after parsing (e.g. two flags that conflict)
    spdlog::error("{}: {}", e.get_name(), e.what());
    return 2;
  } catch (const Interrupted& e) {  // a run that stops at SIGINT/SIGTERM and keeps nothing (export)
    spdlog::warn("{}; nothing was written", e.what());
    return InterruptExitCode(e.signal());
  } catch (const Error& e) {
    spdlog::error("{}", e.what());
  } catch (const std::exception& e) {
    spdlog::error("unexpected failure: {}", e.what());
  }
  return 1;
}

}  // namespace hdrslam
