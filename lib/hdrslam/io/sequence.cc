// Sequence, bracketed and exposure-stack readers: everything is validated here, once, so that later stages
// can trust timestamps, exposures and paths. Every message names the file and line at fault.
#include "hdrslam/io/sequence.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <map>

#include "hdrslam/io/text_table.h"
#include "hdrslam/util/atomic_file.h"
#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"
#include "hdrslam/util/input_file.h"

namespace hdrslam {
namespace fs = std::filesystem;
namespace {

// An exposure.txt line belongs to the rgb frame whose timestamp is within this window (docs/formats.md).
constexpr double kExposureMatchS = 0.001;

// The physical range of a recorded exposure (docs/formats.md "exposure.txt"): 1 us to 60 s, and a gain of 0.01 to
// 1000. Every reader of exposure.txt, brackets.txt and exposure-stack list files rejects values outside it, naming
// the line: one `1e308` among 8 ms lines cut a model's radiance a thousandfold, with exit 0.
constexpr double kMinExposureMs = 0.001;
constexpr double kMaxExposureMs = 60000.0;
constexpr double kMinGain = 0.01;
constexpr double kMaxGain = 1000.0;
// ReadSequence warns about a frame whose effective exposure (exposure_ms x gain) is more than this factor away
// from both its neighbours' (a typo such as 8000 among 8 ms frames); stacks sweep by nature and are not checked.
constexpr double kExposureJumpWarning = 64.0;

fs::path DirectoryOf(const fs::path& file) { return fs::absolute(file).parent_path(); }

fs::path Resolve(const fs::path& directory, const std::string& relative) {
  return (directory / relative).lexically_normal();
}

// True for a regular file, false when nothing is there. Anything else (a FIFO, a directory, a symlink loop) is
// an error naming it, not an optional file silently absent.
bool Exists(const fs::path& path) {
  const std::string type = DescribeFileType(path);
  if (type.empty()) return false;
  if (type != "a regular file") ThrowFileError(path, "is " + type + ", not a regular file");
  return true;
}

// An image the index lists: "INDEX:LINE: image file 'PATH' not found" (or "is a FIFO, not a regular file").
void CheckListedImage(const TextTable& table, const TextRow& row, const fs::path& path) {
  const std::string type = DescribeFileType(path);
  if (type == "a regular file") return;
  table.Fail(row, type.empty() ? fmt::format("image file '{}' not found", path.string())
                               : fmt::format("image file '{}' is {}, not a regular file", path.string(), type));
}

// The path as written into an index: relative to the index file's directory. A relative `path` is taken as
// relative to the working directory, like any path a program is given.
std::string PathForIndex(const fs::path& index_file, const fs::path& path, std::size_t entry) {
  const std::string text = path.empty() ? std::string()
                                        : fs::absolute(path).lexically_normal().lexically_relative(
                                              DirectoryOf(index_file).lexically_normal()).generic_string();
  if (text.empty()) ThrowFileError(index_file, fmt::format("refusing to write: entry {} has an empty path", entry));
  if (text.find_first_of(" \t\r\n#") != std::string::npos)
    ThrowFileError(index_file,
                   fmt::format("refusing to write: path '{}' of entry {} contains whitespace or '#'", text, entry));
  return text;
}

// Formats a timestamp as written (microseconds) and checks it increases strictly at that resolution.
std::string StampForIndex(const fs::path& file, double timestamp, double& previous, std::size_t entry) {
  const std::string stamp = fmt::format("{:.6f}", timestamp);
  const double written = std::stod(stamp);
  if (!std::isfinite(timestamp) || !(written > previous))
    ThrowFileError(file, fmt::format("refusing to write: entry {} has timestamp {} not greater than the previous one "
                                     "(at 1 us resolution)",
                                     entry, stamp));
  previous = written;
  return stamp;
}

// Exposure and gain in their physical range (sequence.h), or an error naming the line.
void CheckExposure(const TextTable& table, const TextRow& row, double exposure_ms) {
  if (!(exposure_ms >= kMinExposureMs && exposure_ms <= kMaxExposureMs))
    table.Fail(row, fmt::format("exposure_ms {} is outside the physical range [{}, {}] ms (1 us to 60 s)", exposure_ms,
                                kMinExposureMs, kMaxExposureMs));
}

void CheckGain(const TextTable& table, const TextRow& row, double gain) {
  if (!(gain >= kMinGain && gain <= kMaxGain))
    table.Fail(row, fmt::format("gain {} is outside the physical range [{}, {}]", gain, kMinGain, kMaxGain));
}

void CheckIncreasing(const TextTable& table, const TextRow& row, double timestamp, double previous, int previous_line) {
  if (timestamp == previous)
    table.Fail(row, fmt::format("duplicate timestamp {:.6f} (also on line {})", timestamp, previous_line));
  if (timestamp < previous)
    table.Fail(row, fmt::format("timestamp {:.6f} is smaller than the previous one ({:.6f} on line {})", timestamp,
                                previous, previous_line));
}

// Index of the entry with the nearest timestamp within `max_difference_s`, or -1. `sorted` increases strictly.
template <typename T>
int Nearest(const std::vector<T>& sorted, double timestamp, double max_difference_s) {
  const auto after = std::lower_bound(sorted.begin(), sorted.end(), timestamp,
                                      [](const T& entry, double t) { return entry.timestamp < t; });
  int best = -1;
  double best_difference = INFINITY;
  if (after != sorted.end()) {
    best = static_cast<int>(after - sorted.begin());
    best_difference = after->timestamp - timestamp;
  }
  if (after != sorted.begin() && timestamp - std::prev(after)->timestamp <= best_difference) {
    best = static_cast<int>(after - sorted.begin()) - 1;
    best_difference = timestamp - std::prev(after)->timestamp;
  }
  return best_difference <= max_difference_s ? best : -1;
}

CameraInfo ReadCamera(const fs::path& directory, const SequenceReadOptions& options) {
  const fs::path yaml = directory / "camera.yaml";
  if (Exists(yaml)) {
    if (options.camera_preset)
      spdlog::warn("{}: camera.yaml present, ignoring camera preset '{}'", directory.string(), *options.camera_preset);
    return ReadCameraYaml(yaml);
  }
  if (options.camera_preset) return TumCameraPreset(*options.camera_preset);
  ThrowFileError(yaml, "file not found, and no camera preset (fr1|fr2|fr3) was given");
}

void CheckDirectory(const fs::path& directory) { CheckInputDirectory(directory); }

std::optional<std::vector<StampedPose>> ReadOptionalGroundTruth(const fs::path& directory) {
  const fs::path file = directory / "groundtruth.txt";
  if (!Exists(file)) return std::nullopt;
  return ReadTumTrajectory(file);
}

// exposure.txt rows (torn last row already dropped) -> records, one per row.
std::vector<ExposureRecord> ParseExposures(const TextTable& table) {
  std::vector<ExposureRecord> records;
  records.reserve(table.rows.size());
  int previous_line = 0;
  for (const TextRow& row : table.rows) {
    if (row.fields.size() != 2 && row.fields.size() != 3)
      table.Fail(row, fmt::format("expected 'timestamp exposure_ms [gain]', found {} field(s)", row.fields.size()));
    ExposureRecord record;
    record.timestamp = table.Double(row, 0, "timestamp");
    record.exposure_ms = table.Double(row, 1, "exposure_ms");
    if (row.fields.size() == 3) record.gain = table.Double(row, 2, "gain");
    CheckExposure(table, row, record.exposure_ms);
    CheckGain(table, row, record.gain);
    if (!records.empty()) CheckIncreasing(table, row, record.timestamp, records.back().timestamp, previous_line);
    previous_line = row.line;
    records.push_back(record);
  }
  return records;
}

// A frame whose effective exposure is more than kExposureJumpWarning x away from both neighbours' is most
// likely a typo (8000 among 8 ms frames); a camera may do it, so it is a warning naming the line, not an error.
void WarnExposureJumps(const TextTable& table, const std::vector<ExposureRecord>& records) {
  const auto effective = [&](std::size_t k) { return records[k].exposure_ms * records[k].gain; };
  const auto far = [](double a, double b) { return std::max(a, b) > kExposureJumpWarning * std::min(a, b); };
  for (std::size_t i = 1; i + 1 < records.size(); ++i) {
    if (!far(effective(i), effective(i - 1)) || !far(effective(i), effective(i + 1))) continue;
    spdlog::warn("{}:{}: exposure {:g} ms x gain {:g} is more than {:g}x away from both neighbouring frames' ({:g} ms "
                 "on line {}, {:g} ms on line {}, exposure x gain); a typo?",
                 table.path.string(), table.rows[i].line, records[i].exposure_ms, records[i].gain,
                 kExposureJumpWarning, effective(i - 1), table.rows[i - 1].line, effective(i + 1),
                 table.rows[i + 1].line);
  }
}

// Pairs each rgb frame with its exposure line: one line per frame, in order, within kExposureMatchS. A sequence
// (not a stack, whose exposures sweep by nature) also warns about exposure jumps.
std::vector<ExposureRecord> MatchExposures(const fs::path& rgb_file, const std::vector<TimedPath>& rgb,
                                           const fs::path& exposure_file, bool warn_jumps) {
  TextTable table = ReadTextTable(exposure_file);
  DropTornLastRow(table, 2);
  const std::vector<ExposureRecord> records = ParseExposures(table);
  for (std::size_t i = 0; i < std::min(records.size(), rgb.size()); ++i) {
    if (std::abs(records[i].timestamp - rgb[i].timestamp) > kExposureMatchS)
      table.Fail(table.rows[i], fmt::format("timestamp {:.6f} does not match the rgb frame at {}:{} ({:.6f}); each rgb "
                                            "frame needs one exposure line, in order, within 1 ms",
                                            records[i].timestamp, rgb_file.string(), rgb[i].line, rgb[i].timestamp));
  }
  if (records.size() > rgb.size())
    table.Fail(table.rows[rgb.size()],
               fmt::format("exposure line without an rgb frame ({} has {} frame(s), {} has {} "
                           "exposure line(s))",
                           rgb_file.string(), rgb.size(), exposure_file.filename().string(), records.size()));
  if (records.size() < rgb.size())
    ThrowFileError(exposure_file,
                   fmt::format("no exposure line for the rgb frame at {}:{} ({:.6f}); {} has {} frame(s), this file {} "
                               "exposure line(s)",
                               rgb_file.string(), rgb[records.size()].line, rgb[records.size()].timestamp,
                               rgb_file.filename().string(), rgb.size(), records.size()));
  if (warn_jumps) WarnExposureJumps(table, records);
  return records;
}


// A shutter time in seconds as cameras print it: a number or a fraction "1/250".
double ShutterSeconds(const TextTable& table, const TextRow& row) {
  const std::string& field = row.fields[1];
  const auto slash = field.find('/');
  if (slash == std::string::npos) return table.Double(row, 1, "exposure_s");
  TextRow parts{row.line, {field.substr(0, slash), field.substr(slash + 1)}};
  const double numerator = table.Double(parts, 0, "the shutter time's numerator");
  const double denominator = table.Double(parts, 1, "the shutter time's denominator");
  if (!(denominator > 0.0)) table.Fail(row, fmt::format("shutter time '{}' divides by {}", field, denominator));
  return numerator / denominator;
}

// The `path exposure` lines of a list (docs/formats.md), paths relative to `directory`.
ExposureStack ParseExposureList(const TextTable& table, const fs::path& directory, ExposureUnit unit) {
  const bool seconds = unit == ExposureUnit::kSeconds;
  ExposureStack stack;
  for (const TextRow& row : table.rows) {
    if (row.fields.size() != 2)
      table.Fail(row, fmt::format("expected 'path {}', found {} field(s)", seconds ? "exposure_s" : "exposure_ms",
                                  row.fields.size()));
    StackImage image;
    image.path = Resolve(directory, row.fields[0]);
    if (seconds) {
      image.exposure_ms = 1000.0 * ShutterSeconds(table, row);
    } else {
      if (row.fields[1].find('/') != std::string::npos)
        table.Fail(row, fmt::format("expected a finite number for exposure_ms, found '{}' (a shutter time in "
                                    "seconds? --exposure-unit s reads those)", Excerpt(row.fields[1])));
      image.exposure_ms = table.Double(row, 1, "exposure_ms");
    }
    image.line = row.line;
    CheckExposure(table, row, image.exposure_ms);
    CheckListedImage(table, row, image.path);
    stack.images.push_back(std::move(image));
  }
  if (stack.images.empty()) ThrowFileError(table.path, "no images");
  return stack;
}

}  // namespace

bool SequenceReadOptions::Check() const {
  if (camera_preset)
    HDRSLAM_CHECK(*camera_preset == "fr1" || *camera_preset == "fr2" || *camera_preset == "fr3",
                  "SequenceReadOptions.camera_preset = '{}' must be fr1, fr2 or fr3", *camera_preset);
  HDRSLAM_CHECK_OPTION_FINITE_GT(SequenceReadOptions, max_association_s, 0);
  return true;
}

std::vector<TimedPath> ReadTimedPathIndex(const fs::path& index_file) {
  TextTable table = ReadTextTable(index_file);
  DropTornLastRow(table, 2);
  const fs::path directory = DirectoryOf(index_file);
  std::vector<TimedPath> entries;
  entries.reserve(table.rows.size());
  for (const TextRow& row : table.rows) {
    if (row.fields.size() != 2)
      table.Fail(row, fmt::format("expected 'timestamp path', found {} field(s)", row.fields.size()));
    TimedPath entry;
    entry.timestamp = table.Double(row, 0, "timestamp");
    entry.path = Resolve(directory, row.fields[1]);
    entry.line = row.line;
    if (!entries.empty()) CheckIncreasing(table, row, entry.timestamp, entries.back().timestamp, entries.back().line);
    CheckListedImage(table, row, entry.path);
    entries.push_back(std::move(entry));
  }
  return entries;
}

std::vector<ExposureRecord> ReadExposureIndex(const fs::path& exposure_file) {
  TextTable table = ReadTextTable(exposure_file);
  DropTornLastRow(table, 2);
  return ParseExposures(table);
}

void WriteTimedPathIndex(const fs::path& index_file, const std::vector<TimedPath>& entries,
                         const std::string& header_comment) {
  std::string text;
  for (std::size_t begin = 0; begin <= header_comment.size() && !header_comment.empty();) {
    const std::size_t end = std::min(header_comment.find('\n', begin), header_comment.size());
    text += "# " + header_comment.substr(begin, end - begin) + "\n";
    begin = end + 1;
  }
  text += "# timestamp filename\n";
  double previous = -INFINITY;
  for (std::size_t i = 0; i < entries.size(); ++i) {
    const std::string stamp = StampForIndex(index_file, entries[i].timestamp, previous, i);
    text += stamp + " " + PathForIndex(index_file, entries[i].path, i) + "\n";
  }
  WriteTextFileAtomic(index_file, text);
}

void WriteExposureIndex(const fs::path& exposure_file, const std::vector<ExposureRecord>& records) {
  std::string text = "# timestamp exposure_ms gain\n";
  double previous = -INFINITY;
  for (std::size_t i = 0; i < records.size(); ++i) {
    const ExposureRecord& record = records[i];
    const std::string stamp = StampForIndex(exposure_file, record.timestamp, previous, i);
    if (!std::isfinite(record.exposure_ms) || !(record.exposure_ms > 0.0))
      ThrowFileError(exposure_file, fmt::format("refusing to write: entry {} has exposure_ms {} (must be > 0)", i,
                                                record.exposure_ms));
    if (!std::isfinite(record.gain) || !(record.gain > 0.0))
      ThrowFileError(exposure_file,
                     fmt::format("refusing to write: entry {} has gain {} (must be > 0)", i, record.gain));
    text += fmt::format("{} {:.9g} {:.9g}\n", stamp, record.exposure_ms, record.gain);
  }
  WriteTextFileAtomic(exposure_file, text);
}

Sequence ReadSequence(const fs::path& directory, const SequenceReadOptions& options) {
  options.Check();
  CheckDirectory(directory);
  Sequence sequence;
  sequence.directory = fs::absolute(directory).lexically_normal();
  sequence.camera = ReadCamera(sequence.directory, options);

  const fs::path rgb_file = sequence.directory / "rgb.txt";
  const fs::path depth_file = sequence.directory / "depth.txt";
  const std::vector<TimedPath> rgb = ReadTimedPathIndex(rgb_file);
  const std::vector<TimedPath> depth = ReadTimedPathIndex(depth_file);
  if (rgb.empty()) ThrowFileError(rgb_file, "no frames");

  std::vector<ExposureRecord> exposures;
  const fs::path exposure_file = sequence.directory / "exposure.txt";
  sequence.has_exposures = Exists(exposure_file);
  if (sequence.has_exposures) exposures = MatchExposures(rgb_file, rgb, exposure_file, true);

  const auto groundtruth = ReadOptionalGroundTruth(sequence.directory);
  sequence.has_groundtruth = groundtruth.has_value();

  sequence.frames.reserve(rgb.size());
  for (std::size_t i = 0; i < rgb.size(); ++i) {
    SequenceFrame frame;
    frame.timestamp = rgb[i].timestamp;
    frame.rgb = rgb[i].path;
    const int d = Nearest(depth, frame.timestamp, options.max_association_s);
    if (d >= 0) {
      frame.depth = depth[d].path;
    } else if (options.require_depth) {
      ThrowFileError(rgb_file, rgb[i].line,
                     fmt::format("no depth image within {} s of timestamp {:.6f} in {}", options.max_association_s,
                                 frame.timestamp, depth_file.string()));
    }
    if (sequence.has_exposures) frame.exposure = exposures[i];
    if (groundtruth) {
      if (auto pose = NearestPose(*groundtruth, frame.timestamp, options.max_association_s))
        frame.world_from_camera = pose->world_from_camera;
    }
    sequence.frames.push_back(std::move(frame));
  }
  return sequence;
}

BracketedSequence ReadBracketed(const fs::path& directory, const SequenceReadOptions& options) {
  options.Check();
  CheckDirectory(directory);
  BracketedSequence sequence;
  sequence.directory = fs::absolute(directory).lexically_normal();
  sequence.camera = ReadCamera(sequence.directory, options);

  const fs::path brackets_file = sequence.directory / "brackets.txt";
  const fs::path depth_file = sequence.directory / "depth.txt";
  TextTable table = ReadTextTable(brackets_file);
  DropTornLastRow(table, 3);
  int frame_line = 0;                        // first line of the current frame's group
  std::map<double, int> exposures_in_frame;  // exposure_ms -> line
  for (const TextRow& row : table.rows) {
    if (row.fields.size() != 3)
      table.Fail(row, fmt::format("expected 'timestamp exposure_ms path', found {} field(s)", row.fields.size()));
    const double timestamp = table.Double(row, 0, "timestamp");
    const double exposure_ms = table.Double(row, 1, "exposure_ms");
    CheckExposure(table, row, exposure_ms);
    const fs::path path = Resolve(sequence.directory, row.fields[2]);
    CheckListedImage(table, row, path);
    if (sequence.frames.empty() || timestamp != sequence.frames.back().timestamp) {
      if (!sequence.frames.empty() && timestamp < sequence.frames.back().timestamp)
        table.Fail(row, fmt::format("timestamp {:.6f} is smaller than the previous frame's ({:.6f} on line {}); the "
                                    "shots of a frame must be on consecutive lines, frames in increasing time",
                                    timestamp, sequence.frames.back().timestamp, frame_line));
      BracketedFrame frame;
      frame.timestamp = timestamp;
      sequence.frames.push_back(std::move(frame));
      frame_line = row.line;
      exposures_in_frame.clear();
    }
    const auto [it, inserted] = exposures_in_frame.emplace(exposure_ms, row.line);
    if (!inserted)
      table.Fail(row, fmt::format("duplicate exposure {} ms for timestamp {:.6f} (also on line {})", exposure_ms,
                                  timestamp, it->second));
    sequence.frames.back().shots.push_back({exposure_ms, path});
  }
  if (sequence.frames.empty()) ThrowFileError(brackets_file, "no frames");

  const std::vector<TimedPath> depth = ReadTimedPathIndex(depth_file);
  const auto groundtruth = ReadOptionalGroundTruth(sequence.directory);
  for (BracketedFrame& frame : sequence.frames) {
    std::sort(frame.shots.begin(), frame.shots.end(),
              [](const BracketedShot& a, const BracketedShot& b) { return a.exposure_ms < b.exposure_ms; });
    const int d = Nearest(depth, frame.timestamp, options.max_association_s);
    if (d >= 0) {
      frame.depth = depth[d].path;
    } else if (options.require_depth) {
      ThrowFileError(brackets_file, fmt::format("no depth image within {} s of timestamp {:.6f} in {}",
                                                options.max_association_s, frame.timestamp, depth_file.string()));
    }
    if (groundtruth) {
      if (auto pose = NearestPose(*groundtruth, frame.timestamp, options.max_association_s))
        frame.world_from_camera = pose->world_from_camera;
    }
  }
  return sequence;
}

ExposureStack ReadExposureStack(const fs::path& list_or_directory, ExposureUnit unit) {
  CheckInputFileOrDirectory(list_or_directory);
  std::error_code ec;
  ExposureStack stack;
  stack.source = fs::absolute(list_or_directory).lexically_normal();

  if (fs::is_directory(stack.source, ec)) {
    const fs::path rgb_file = stack.source / "rgb.txt";
    const fs::path exposure_file = stack.source / "exposure.txt";
    const std::vector<TimedPath> rgb = ReadTimedPathIndex(rgb_file);
    if (!Exists(exposure_file))
      ThrowFileError(exposure_file, "file not found; an exposure stack directory needs exposure times");
    const std::vector<ExposureRecord> exposures = MatchExposures(rgb_file, rgb, exposure_file, false);
    bool warned = false;
    for (std::size_t i = 0; i < rgb.size(); ++i) {
      if (exposures[i].gain != 1.0 && !warned) {
        spdlog::warn("{}: gain != 1; the stack uses the effective exposure exposure_ms * gain", exposure_file.string());
        warned = true;
      }
      stack.images.push_back({rgb[i].path, exposures[i].exposure_ms * exposures[i].gain, 0});
    }
    if (stack.images.empty()) ThrowFileError(rgb_file, "no images");
    return stack;
  }

  // A list file is written by hand or at once, never appended while recording: no torn-line rule, a short
  // last line is an error like any other.
  ExposureStack list = ParseExposureList(ReadTextTable(stack.source), stack.source.parent_path(), unit);
  list.source = stack.source;
  return list;
}

ExposureStack ReadExposureListText(const std::string& text, const fs::path& name, const fs::path& directory,
                                   ExposureUnit unit) {
  ExposureStack stack = ParseExposureList(ParseTextTable(text, name), fs::absolute(directory), unit);
  stack.source = name;
  return stack;
}

void WriteExposureList(const fs::path& list_file, const std::vector<StackImage>& images) {
  std::string text = "# path exposure_ms\n";
  for (std::size_t i = 0; i < images.size(); ++i) {
    if (!std::isfinite(images[i].exposure_ms) || !(images[i].exposure_ms > 0.0))
      ThrowFileError(list_file, fmt::format("refusing to write: image {} has exposure_ms {} (must be > 0)", i,
                                            images[i].exposure_ms));
    text += fmt::format("{} {:.9g}\n", PathForIndex(list_file, images[i].path, i), images[i].exposure_ms);
  }
  WriteTextFileAtomic(list_file, text);
}

}  // namespace hdrslam
