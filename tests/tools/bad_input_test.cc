// The bad-input corpus of issue 7: every category of bad input (truncated and corrupt PNG/EXR/PLY, wrong sizes,
// NaN/Inf, a non-monotone CRF, zero/negative exposures, non-monotone or duplicate timestamps, empty depth, missing
// files, an unwritable output directory, a full disk) for every tool that reads it. One table: each case writes its
// bad input into a fresh directory, runs one tool, and checks the exit code, that the message names the culprit
// (file, and line where the tool knows it), and that no output, temporary or OUTDIR.partial was left behind.
#include <gtest/gtest.h>

#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <random>
#include <sstream>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>
#include <spdlog/fmt/fmt.h>

#include "hdrslam/io/camera.h"
#include "hdrslam/io/image_io.h"
#include "hdrslam/io/sequence.h"
#include "support/png_declaring_size.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using testing::Quote;
using testing::ReadText;
using testing::RunToolCommand;
using testing::TempDir;
using testing::WriteText;

// What a case's setup writes into and what its command, message and outputs refer to: "{b}" in a command, message
// or output stands for `base` (the valid inputs, shared, never modified), "{d}" for `dir` (the case's own
// directory), "{line}" for `line` (set by the setup when it edits a line).
struct CaseContext {
  fs::path base, dir;
  int line = 0;
};

struct BadInputCase {
  std::string name;
  std::function<void(CaseContext&)> setup;
  std::string tool;
  std::string args;                 // shell-quoted by the placeholders' expansion ({b}, {d} are quoted paths)
  int exit_code = 1;
  std::string message;              // must appear in the output
  std::vector<std::string> absent;  // must not exist afterwards ("{d}/out", ...)
  std::vector<std::string> present = {};  // must exist afterwards (a frame skipped with a warning)
  // > 0: run under `ulimit -f` of this many shell blocks with SIGXFSZ ignored, so writes past it fail (EFBIG) as
  // on a full disk instead of killing the tool.
  int file_size_limit_blocks = 0;
  std::function<void(const CaseContext&)> check = {};  // further assertions on what was left
};

std::string Expand(std::string text, const CaseContext& c, bool quote) {
  auto replace = [&](const std::string& key, const std::string& value) {
    for (std::size_t at = text.find(key); at != std::string::npos; at = text.find(key, at + value.size()))
      text.replace(at, key.size(), value);
  };
  // A placeholder followed by a path ("{d}/seq") is quoted as a whole: the path runs to the next space.
  if (quote) {
    std::string out;
    std::istringstream words(text);
    std::string word;
    while (words >> word) {
      if (!out.empty()) out += ' ';
      out += word.find('{') != std::string::npos ? "'" + word + "'" : word;
    }
    text = out;
  }
  replace("{b}", c.base.string());
  replace("{d}", c.dir.string());
  replace("{line}", std::to_string(c.line));
  return text;
}

// ---- editing helpers -------------------------------------------------------------------------------------------

std::vector<std::string> Lines(const fs::path& file) {
  std::vector<std::string> lines;
  std::istringstream in(ReadText(file));
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

void WriteLines(const fs::path& file, const std::vector<std::string>& lines) {
  std::string text;
  for (const std::string& line : lines) text += line + "\n";
  WriteText(file, text);
}

bool IsRecord(const std::string& line) { return !line.empty() && line[0] != '#'; }

// The index (0-based) into Lines(file) of the record-th record (comment and blank lines not counted).
std::size_t RecordIndex(const std::vector<std::string>& lines, int record) {
  int seen = -1;
  for (std::size_t i = 0; i < lines.size(); ++i)
    if (IsRecord(lines[i]) && ++seen == record) return i;
  ADD_FAILURE() << "no record " << record;
  return 0;
}

std::vector<std::string> Fields(const std::string& line) {
  std::vector<std::string> fields;
  std::istringstream in(line);
  for (std::string f; in >> f;) fields.push_back(f);
  return fields;
}

std::string Field(const fs::path& file, int record, int field) {
  const auto lines = Lines(file);
  return Fields(lines[RecordIndex(lines, record)]).at(field);
}

// Sets field `field` of record `record` to `value`; returns the 1-based line number.
int SetField(const fs::path& file, int record, int field, const std::string& value) {
  auto lines = Lines(file);
  const std::size_t i = RecordIndex(lines, record);
  auto fields = Fields(lines[i]);
  fields.at(field) = value;
  std::string line;
  for (const std::string& f : fields) line += (line.empty() ? "" : " ") + f;
  lines[i] = line;
  WriteLines(file, lines);
  return static_cast<int>(i) + 1;
}

// Removes record `record`; returns its 1-based line number.
int DeleteRecord(const fs::path& file, int record) {
  auto lines = Lines(file);
  const std::size_t i = RecordIndex(lines, record);
  lines.erase(lines.begin() + static_cast<std::ptrdiff_t>(i));
  WriteLines(file, lines);
  return static_cast<int>(i) + 1;
}

// The first half of the file: a write cut off by a crash.
void Truncate(const fs::path& file) {
  const std::string bytes = ReadText(file);
  WriteText(file, bytes.substr(0, bytes.size() / 2));
}

// The first 24 bytes (a PNG's signature and the start of its header, an EXR's magic) kept, the rest random:
// a file that claims its format and is not.
void Garble(const fs::path& file) {
  std::string bytes = ReadText(file);
  std::mt19937 rng(7);
  for (std::size_t i = 24; i < bytes.size(); ++i) bytes[i] = static_cast<char>(rng() & 0xff);
  WriteText(file, bytes);
}

void Copy(const fs::path& from, const fs::path& to) {
  fs::create_directories(to.parent_path());
  fs::copy(from, to, fs::copy_options::recursive | fs::copy_options::overwrite_existing);
}

// The frame's image file named by record `record` of `index` (rgb.txt, depth.txt, a list file).
fs::path IndexedFile(const fs::path& index, int record, int field) {
  return index.parent_path() / Field(index, record, field);
}

cv::Mat Constant(int width, int height, int type, double value) { return cv::Mat(height, width, type, cv::Scalar::all(value)); }

// ---- the valid inputs, made once ------------------------------------------------------------------------------

struct Base {
  TempDir dir;
  Base() {
    WriteCameraYaml(dir / "camera.yaml", testing::ScaledCamera(160, 120));
    auto run = [](const std::string& tool, const std::string& args) {
      const auto result = RunToolCommand(tool, args);
      if (result.exit_code != 0) ADD_FAILURE() << tool << " " << args << "\n" << result.output;
    };
    // 0.5 s of the office at 20 frames/s (11 frames, 160x120) at a fixed exposure, its model, and small stacks.
    run("capture", "-q --source synthetic:office --camera " + Quote(dir / "camera.yaml") +
                       " --duration 0.5 --fps 20 --texel 0.03 --controller fixed --exposure 8 -o " + Quote(dir / "seq"));
    run("reconstruct", "-q " + Quote(dir / "seq") + " -o " + Quote(dir / "model") + " --world groundtruth");
    run("capture", "-q simulate crf-stack --width 96 --height 72 --exposures 8 -o " + Quote(dir / "stack"));
    run("capture", "-q simulate flat-field --width 96 --height 72 --frames 8 -o " + Quote(dir / "flat"));
  }
};

// ---- the corpus -------------------------------------------------------------------------------------------------

// Setup helpers shared by many cases.
auto CopySeq = [](CaseContext& c) { Copy(c.base / "seq", c.dir / "seq"); };
auto CopyStack = [](CaseContext& c) { Copy(c.base / "stack", c.dir); };
auto CopyFlat = [](CaseContext& c) { Copy(c.base / "flat", c.dir); };
auto FileInTheWay = [](CaseContext& c) { WriteText(c.dir / "file", "a regular file, not a directory\n"); };

// A copy of the true CRF with one value of row `row` (1 R, 2 G, 3 B) replaced.
auto BadCrf(int row, int level, std::string value) {
  return [=](CaseContext& c) {
    Copy(c.base / "seq" / "truth" / "crf_true.txt", c.dir / "crf.txt");
    c.line = SetField(c.dir / "crf.txt", row, level, value);
  };
}
// The true vignetting map, cut off half-way.
auto TruncatedExr = [](CaseContext& c) {
  Copy(c.base / "seq" / "truth" / "vignetting_true.exr", c.dir / "v.exr");
  Truncate(c.dir / "v.exr");
};
auto SmallExr = [](CaseContext& c) { WriteImage(c.dir / "v.exr", Constant(40, 30, CV_32FC3, 1.0)); };
auto NanExr = [](CaseContext& c) {
  cv::Mat map = Constant(160, 120, CV_32FC3, 1.0);
  map.at<cv::Vec3f>(60, 80)[1] = std::numeric_limits<float>::quiet_NaN();
  WriteImage(c.dir / "v.exr", map);
};
// The scene's ground-truth path, for the trajectory readers.
auto Trajectories = [](CaseContext& c) {
  Copy(c.base / "seq" / "groundtruth.txt", c.dir / "gt.txt");
  Copy(c.base / "seq" / "groundtruth.txt", c.dir / "est.txt");
};
// The base model with floats `first`.. of vertex `vertex`'s record (x y z nx ny nz radius ...) replaced.
auto PlyVertex(int vertex, int first, std::vector<float> values) {
  return [=](CaseContext& c) {
    std::string ply = ReadText(c.base / "model" / "model.ply");
    const std::size_t at = ply.find("end_header\n") + 11 + 64 * static_cast<std::size_t>(vertex) + 4 * first;
    ply.replace(at, 4 * values.size(), reinterpret_cast<const char*>(values.data()), 4 * values.size());
    WriteText(c.dir / "m.ply", ply);
  };
}
// The base camera.yaml with another image size; the line of `width`.
auto CameraOfSize(int width, int height) {
  return [=](CaseContext& c) {
    std::string yaml = ReadText(c.base / "camera.yaml");
    for (const auto& [key, value] : {std::pair{std::string("width:"), width}, std::pair{std::string("height:"), height}}) {
      const std::size_t at = yaml.find(key);
      yaml.replace(at, yaml.find('\n', at) - at, key + " " + std::to_string(value));
    }
    WriteText(c.dir / "camera.yaml", yaml);
    const auto lines = Lines(c.dir / "camera.yaml");
    for (std::size_t i = 0; i < lines.size(); ++i)
      if (lines[i].rfind("width:", 0) == 0) c.line = static_cast<int>(i) + 1;
  };
}
template <typename... F>
std::function<void(CaseContext&)> All(F... f) {
  return [=](CaseContext& c) { (f(c), ...); };
}

std::vector<BadInputCase> Corpus() {
  const std::string crf_out = "-q -o {d}/out/crf.txt --report {d}/out/crf.json --plot {d}/out/crf.png";
  const std::vector<std::string> crf_outputs = {"{d}/out/crf.txt", "{d}/out/crf.json", "{d}/out/crf.png"};
  const std::string crf_args = "{d}/stack.txt " + crf_out;
  const std::string vig_out = " -q -o {d}/out/v.exr --report {d}/out/v.json --plot {d}/out/v.png";
  const std::vector<std::string> vig_outputs = {"{d}/out/v.exr", "{d}/out/v.json", "{d}/out/v.png"};
  const std::string vig_args = "flat-field {d}/flat.txt --crf {d}/crf.txt" + vig_out;
  const std::string rec_args = "-q {d}/seq -o {d}/out";
  const std::vector<std::string> rec_outputs = {"{d}/out", "{d}/out.partial"};
  const std::string exp_args = "-q {b}/model/model.ply -o {d}/out --orbit 2 --camera {b}/camera.yaml";
  const std::string pose_args = "-q {b}/model/model.ply -o {d}/out --camera {b}/camera.yaml --poses {d}/gt.txt";
  const std::string merge_args = "merge {d}/stack.txt --crf {d}/crf_true.txt -q -o {d}/out/merged.exr";
  const std::string cap_args =
      "-q --source synthetic:office --camera {b}/camera.yaml --duration 0.2 --fps 10 --texel 0.03 "
      "--controller fixed --exposure 8 -o {d}/seq";
  auto out_dir = [](CaseContext& c) { fs::create_directories(c.dir / "out"); };
  auto edit = [](std::string file, int record, int field, std::string value) {
    return [=](CaseContext& c) { c.line = SetField(c.dir / file, record, field, value); };
  };
  // Record `record`'s timestamp set to record `from`'s (a duplicate, or a decrease when from > record).
  auto stamp_of = [](std::string file, int record, int from) {
    return [=](CaseContext& c) { c.line = SetField(c.dir / file, record, 0, Field(c.dir / file, from, 0)); };
  };
  auto frame_file = [](std::string index, int record, std::function<void(const fs::path&)> f) {
    return [=](CaseContext& c) { f(IndexedFile(c.dir / index, record, 1)); };
  };
  auto truncate = [](const fs::path& p) { Truncate(p); };
  auto garble = [](const fs::path& p) { Garble(p); };

  std::vector<BadInputCase> cases = {
      // ---- hdrslam-calibrate-crf: an exposure stack (list file or sequence directory) -> crf.txt, report, plot
      {"crf/truncated_png", All(CopyStack, out_dir, [](CaseContext& c) { Truncate(c.dir / "stack_03.png"); }),
       "calibrate-crf", crf_args, 1, "{d}/stack_03.png", crf_outputs},
      {"crf/corrupt_png", All(CopyStack, out_dir, [](CaseContext& c) { Garble(c.dir / "stack_02.png"); }),
       "calibrate-crf", crf_args, 1, "{d}/stack_02.png", crf_outputs},
      {"crf/wrong_size",
       All(CopyStack, out_dir, [](CaseContext& c) { WriteImage(c.dir / "stack_04.png", Constant(48, 36, CV_8UC3, 90)); }),
       "calibrate-crf", crf_args, 1, "stack_04.png", crf_outputs},
      {"crf/nan_exposure", All(CopyStack, out_dir, edit("stack.txt", 2, 1, "nan")), "calibrate-crf", crf_args, 1,
       "{d}/stack.txt:{line}:", crf_outputs},
      {"crf/zero_exposure", All(CopyStack, out_dir, edit("stack.txt", 3, 1, "0")), "calibrate-crf", crf_args, 1,
       "{d}/stack.txt:{line}:", crf_outputs},
      {"crf/negative_exposure", All(CopyStack, out_dir, edit("stack.txt", 1, 1, "-4")), "calibrate-crf", crf_args, 1,
       "{d}/stack.txt:{line}:", crf_outputs},
      {"crf/missing_list", out_dir, "calibrate-crf", "{d}/nothing.txt " + crf_out, 1, "{d}/nothing.txt", crf_outputs},
      {"crf/missing_image", All(CopyStack, out_dir, edit("stack.txt", 2, 0, "gone.png")), "calibrate-crf", crf_args, 1,
       "{d}/stack.txt:{line}:", crf_outputs},
      {"crf/duplicate_timestamp",  // a static-camera sequence directory: rgb.txt + exposure.txt
       All(CopyStack, out_dir,
           [](CaseContext& c) {  // written by hand: the writers refuse such a file
             std::string rgb = "# timestamp filename\n", exposure = "# timestamp exposure_ms gain\n";
             for (int k = 0; k < 8; ++k) {
               const double t = 100.0 + 0.1 * k;
               rgb += fmt::format("{:.6f} stack_{:02d}.png\n", k == 5 ? t - 0.1 : t, k);  // 5 repeats 4's time
               exposure += fmt::format("{:.6f} {} 1\n", t, Field(c.dir / "stack.txt", k, 1));
             }
             WriteText(c.dir / "rgb.txt", rgb);
             WriteText(c.dir / "exposure.txt", exposure);
             c.line = 7;
           }),
       "calibrate-crf", "{d} " + crf_out, 1, "{d}/rgb.txt:{line}:", crf_outputs},
      {"crf/unwritable_output", All(CopyStack, out_dir, FileInTheWay), "calibrate-crf",
       "{d}/stack.txt -q -o {d}/file/crf.txt --report {d}/out/crf.json", 1, "{d}/file/crf.txt",
       {"{d}/out/crf.json"}},
      {"crf/disk_full", All(CopyStack, out_dir), "calibrate-crf", crf_args, 1, "{d}/out/crf", crf_outputs, {}, 8},

      // ---- hdrslam-calibrate-vignetting flat-field: a list of flat-field frames + a CRF -> v.exr, report, plot
      {"vignetting/truncated_png", All(CopyFlat, out_dir, [](CaseContext& c) { Truncate(c.dir / "flat_03.png"); }),
       "calibrate-vignetting", vig_args, 1, "{d}/flat_03.png", vig_outputs},
      {"vignetting/wrong_size",
       All(CopyFlat, out_dir, [](CaseContext& c) { WriteImage(c.dir / "flat_02.png", Constant(48, 36, CV_8UC3, 90)); }),
       "calibrate-vignetting", vig_args, 1, "flat_02.png", vig_outputs},
      {"vignetting/inf_exposure", All(CopyFlat, out_dir, edit("flat.txt", 2, 1, "inf")), "calibrate-vignetting",
       vig_args, 1, "{d}/flat.txt:{line}:", vig_outputs},
      {"vignetting/negative_exposure", All(CopyFlat, out_dir, edit("flat.txt", 4, 1, "-1")), "calibrate-vignetting",
       vig_args, 1, "{d}/flat.txt:{line}:", vig_outputs},
      {"vignetting/non_monotone_crf", All(CopyFlat, out_dir, BadCrf(2, 100, "0.0001")), "calibrate-vignetting",
       vig_args, 1, "{d}/crf.txt:{line}:", vig_outputs},
      {"vignetting/nan_crf", All(CopyFlat, out_dir, BadCrf(1, 50, "nan")), "calibrate-vignetting", vig_args, 1,
       "{d}/crf.txt:{line}:", vig_outputs},
      {"vignetting/truncated_exr_compare", All(CopyFlat, out_dir, TruncatedExr), "calibrate-vignetting",
       vig_args + " --compare {d}/v.exr", 1, "{d}/v.exr", vig_outputs},
      {"vignetting/missing_crf", All(CopyFlat, out_dir), "calibrate-vignetting",
       "flat-field {d}/flat.txt --crf {d}/none.txt" + vig_out, 1, "{d}/none.txt", vig_outputs},
      {"vignetting/scene_duplicate_timestamp", All(CopySeq, out_dir, stamp_of("seq/depth.txt", 6, 5)),
       "calibrate-vignetting", "scene {d}/seq" + vig_out, 1, "{d}/seq/depth.txt:{line}:", vig_outputs},
      {"vignetting/unwritable_output", All(CopyFlat, out_dir, FileInTheWay), "calibrate-vignetting",
       "flat-field {d}/flat.txt --crf {d}/crf.txt -q -o {d}/file/v.exr --report {d}/out/v.json", 1, "{d}/file/v.exr",
       {"{d}/out/v.json"}},
      {"vignetting/disk_full", All(CopyFlat, out_dir), "calibrate-vignetting", vig_args, 1, "{d}/out/v.", vig_outputs,
       {}, 8},

      // ---- hdrslam-reconstruct: a sequence directory (+ CRF, vignetting) -> OUTDIR/{model.ply,trajectory,report}
      {"reconstruct/truncated_rgb_png", All(CopySeq, frame_file("seq/rgb.txt", 5, truncate)), "reconstruct", rec_args,
       1, ".png", rec_outputs},
      {"reconstruct/corrupt_depth_png", All(CopySeq, frame_file("seq/depth.txt", 3, garble)), "reconstruct", rec_args,
       1, ".png", rec_outputs},
      {"reconstruct/depth_size_mismatch",  // skipped with a warning (docs/reconstruct.md)
       All(CopySeq,
           frame_file("seq/depth.txt", 4, [](const fs::path& p) { WriteImage(p, Constant(80, 60, CV_16U, 5000)); })),
       "reconstruct", "{d}/seq -o {d}/out", 0, "skipping frame 4", {"{d}/out.partial"}, {"{d}/out/report.json"}},
      {"reconstruct/one_empty_depth",  // skipped with a warning
       All(CopySeq,
           frame_file("seq/depth.txt", 7, [](const fs::path& p) { WriteImage(p, Constant(160, 120, CV_16U, 0)); })),
       "reconstruct", "{d}/seq -o {d}/out", 0, "skipping frame 7", {"{d}/out.partial"}, {"{d}/out/report.json"}},
      {"reconstruct/all_empty_depth",
       All(CopySeq,
           [](CaseContext& c) {
             for (const SequenceFrame& frame : ReadSequence(c.dir / "seq").frames)
               WriteImage(*frame.depth, Constant(160, 120, CV_16U, 0));
           }),
       "reconstruct", rec_args, 1, "{d}/seq", rec_outputs},
      {"reconstruct/duplicate_rgb_timestamp", All(CopySeq, stamp_of("seq/rgb.txt", 4, 3)), "reconstruct", rec_args, 1,
       "{d}/seq/rgb.txt:{line}:", rec_outputs},
      {"reconstruct/decreasing_depth_timestamp", All(CopySeq, stamp_of("seq/depth.txt", 5, 3)), "reconstruct",
       rec_args, 1, "{d}/seq/depth.txt:{line}:", rec_outputs},
      {"reconstruct/decreasing_exposure_timestamp", All(CopySeq, stamp_of("seq/exposure.txt", 6, 2)), "reconstruct",
       rec_args, 1, "{d}/seq/exposure.txt:{line}:", rec_outputs},
      {"reconstruct/missing_exposure_line",
       All(CopySeq, [](CaseContext& c) { c.line = DeleteRecord(c.dir / "seq" / "exposure.txt", 10); }), "reconstruct",
       rec_args, 1, "{d}/seq/exposure.txt", rec_outputs},
      {"reconstruct/zero_exposure", All(CopySeq, edit("seq/exposure.txt", 2, 1, "0")), "reconstruct", rec_args, 1,
       "{d}/seq/exposure.txt:{line}:", rec_outputs},
      {"reconstruct/nan_exposure", All(CopySeq, edit("seq/exposure.txt", 5, 1, "nan")), "reconstruct", rec_args, 1,
       "{d}/seq/exposure.txt:{line}:", rec_outputs},
      {"reconstruct/nan_groundtruth", All(CopySeq, edit("seq/groundtruth.txt", 1, 2, "nan")), "reconstruct",
       rec_args + " --world groundtruth", 1, "{d}/seq/groundtruth.txt:{line}:", rec_outputs},
      {"reconstruct/non_monotone_crf", All(CopySeq, BadCrf(3, 200, "0.01")), "reconstruct",
       rec_args + " --crf {d}/crf.txt", 1, "{d}/crf.txt:{line}:", rec_outputs},
      {"reconstruct/vignetting_wrong_size", All(CopySeq, SmallExr), "reconstruct", rec_args + " --vignetting {d}/v.exr",
       1, "{d}/v.exr", rec_outputs},
      {"reconstruct/truncated_vignetting_exr", All(CopySeq, TruncatedExr), "reconstruct",
       rec_args + " --vignetting {d}/v.exr", 1, "{d}/v.exr", rec_outputs},
      {"reconstruct/nan_vignetting", All(CopySeq, NanExr), "reconstruct", rec_args + " --vignetting {d}/v.exr", 1,
       "{d}/v.exr", rec_outputs},
      {"reconstruct/missing_rgb_file",
       All(CopySeq, [](CaseContext& c) {
         fs::remove(IndexedFile(c.dir / "seq" / "rgb.txt", 2, 1));
         c.line = static_cast<int>(RecordIndex(Lines(c.dir / "seq" / "rgb.txt"), 2)) + 1;
       }),
       "reconstruct", rec_args, 1, "{d}/seq/rgb.txt:{line}:", rec_outputs},
      {"reconstruct/missing_seqdir", {}, "reconstruct", rec_args, 1, "{d}/seq", rec_outputs},
      {"reconstruct/missing_camera_yaml", All(CopySeq, [](CaseContext& c) { fs::remove(c.dir / "seq" / "camera.yaml"); }),
       "reconstruct", rec_args, 1, "camera.yaml", rec_outputs},
      {"reconstruct/unwritable_output", All(CopySeq, FileInTheWay), "reconstruct", "-q {d}/seq -o {d}/file/out", 1,
       "{d}/file/out", {"{d}/file/out.partial"}},
      {"reconstruct/disk_full", CopySeq, "reconstruct", rec_args, 1, "{d}/out", rec_outputs, {}, 64},

      // ---- hdrslam-export: a surfel PLY (+ poses, camera) -> OUTDIR/{model.ply,views.txt,view_NNN*}; merge
      {"export/truncated_ply", [](CaseContext& c) { Copy(c.base / "model" / "model.ply", c.dir / "m.ply"); Truncate(c.dir / "m.ply"); },
       "export", "-q {d}/m.ply -o {d}/out --orbit 2 --camera {b}/camera.yaml", 1, "{d}/m.ply", {"{d}/out", "{d}/out.partial"}},
      {"export/corrupt_ply_header",
       [](CaseContext& c) {
         std::string ply = ReadText(c.base / "model" / "model.ply");
         ply.replace(ply.find("property float radius"), 21, "property flaot radius");
         WriteText(c.dir / "m.ply", ply);
       },
       "export", "-q {d}/m.ply -o {d}/out --orbit 2 --camera {b}/camera.yaml", 1, "{d}/m.ply", {"{d}/out", "{d}/out.partial"}},
      {"export/nan_in_ply",
       [](CaseContext& c) {  // the first surfel's x (binary little endian float right after the header)
         std::string ply = ReadText(c.base / "model" / "model.ply");
         const float nan = std::numeric_limits<float>::quiet_NaN();
         ply.replace(ply.find("end_header\n") + 11, 4, reinterpret_cast<const char*>(&nan), 4);
         WriteText(c.dir / "m.ply", ply);
       },
       "export", "-q {d}/m.ply -o {d}/out --orbit 2 --camera {b}/camera.yaml", 1, "{d}/m.ply", {"{d}/out", "{d}/out.partial"}},
      {"export/duplicate_pose_timestamp",
       All(Trajectories, [](CaseContext& c) { c.line = SetField(c.dir / "gt.txt", 3, 0, Field(c.dir / "gt.txt", 2, 0)); }),
       "export", pose_args, 1, "{d}/gt.txt:{line}:", {"{d}/out", "{d}/out.partial"}},
      {"export/nan_pose", All(Trajectories, edit("gt.txt", 0, 4, "nan")), "export", pose_args, 1, "{d}/gt.txt:{line}:", {"{d}/out", "{d}/out.partial"}},
      {"export/missing_model", {}, "export", "-q {d}/none.ply -o {d}/out --orbit 2", 2, "{d}/none.ply", {"{d}/out"}},
      {"export/zero_camera_size",
       [](CaseContext& c) {
         Copy(c.base / "camera.yaml", c.dir / "camera.yaml");
         std::string yaml = ReadText(c.dir / "camera.yaml");
         yaml.replace(yaml.find("width:"), yaml.find('\n', yaml.find("width:")) - yaml.find("width:"), "width: 0");
         WriteText(c.dir / "camera.yaml", yaml);
       },
       "export", "-q {b}/model/model.ply -o {d}/out --orbit 2 --camera {d}/camera.yaml", 1, "{d}/camera.yaml",
       {"{d}/out", "{d}/out.partial"}},
      {"export/unwritable_output", FileInTheWay, "export",
       "-q {b}/model/model.ply -o {d}/file/out --orbit 2 --camera {b}/camera.yaml", 1, "{d}/file/out",
       {"{d}/file/out.partial"}},
      {"export/disk_full", {}, "export", exp_args, 1, "{d}/out", {"{d}/out", "{d}/out.partial"}, {}, 64},
      {"export/merge_truncated_png", All(CopyStack, out_dir, [](CaseContext& c) { Truncate(c.dir / "stack_05.png"); }),
       "export", merge_args, 1, "{d}/stack_05.png", {"{d}/out/merged.exr"}},
      {"export/merge_zero_exposure", All(CopyStack, out_dir, edit("stack.txt", 4, 1, "0")), "export", merge_args, 1,
       "{d}/stack.txt:{line}:", {"{d}/out/merged.exr"}},
      {"export/merge_non_monotone_crf",
       All(CopyStack, out_dir, [](CaseContext& c) { c.line = SetField(c.dir / "crf_true.txt", 2, 120, "0"); }),
       "export", merge_args, 1, "{d}/crf_true.txt:{line}:", {"{d}/out/merged.exr"}},
      {"export/merge_vignetting_wrong_size", All(CopyStack, out_dir, SmallExr), "export",
       merge_args + " --vignetting {d}/v.exr", 1, "{d}/v.exr", {"{d}/out/merged.exr"}},
      {"export/merge_corrupt_exr",
       All(CopyStack, out_dir,
           [](CaseContext& c) {
             WriteImage(c.dir / "v.exr", Constant(96, 72, CV_32FC3, 1.0));
             Garble(c.dir / "v.exr");
           }),
       "export", merge_args + " --vignetting {d}/v.exr", 1, "{d}/v.exr", {"{d}/out/merged.exr"}},
      {"export/merge_unwritable_output", All(CopyStack, FileInTheWay), "export",
       "merge {d}/stack.txt --crf {d}/crf_true.txt -q -o {d}/file/merged.exr", 1, "{d}/file/merged.exr", {}},
      {"export/merge_disk_full", All(CopyStack, out_dir), "export", merge_args, 1, "{d}/out/merged.exr",
       {"{d}/out/merged.exr"}, {}, 8},

      // ---- hdrslam-evaluate: trajectories, CRF and vignetting files, exposure stacks, models -> --json, --plot
      {"evaluate/ate_nan", All(Trajectories, out_dir, edit("gt.txt", 4, 7, "inf")), "evaluate",
       "-q ate {d}/gt.txt {d}/est.txt --json {d}/out/e.json", 1, "{d}/gt.txt:{line}:", {"{d}/out/e.json"}},
      {"evaluate/ate_duplicate_timestamp", All(Trajectories, out_dir, stamp_of("est.txt", 6, 5)), "evaluate",
       "-q ate {d}/gt.txt {d}/est.txt --json {d}/out/e.json", 1, "{d}/est.txt:{line}:", {"{d}/out/e.json"}},
      {"evaluate/rpe_decreasing_timestamp", All(Trajectories, out_dir, stamp_of("gt.txt", 8, 2)), "evaluate",
       "-q rpe {d}/gt.txt {d}/est.txt --json {d}/out/e.json", 1, "{d}/gt.txt:{line}:", {"{d}/out/e.json"}},
      {"evaluate/ate_missing_trajectory", All(Trajectories, out_dir), "evaluate",
       "-q ate {d}/gt.txt {d}/none.txt --json {d}/out/e.json", 1, "{d}/none.txt", {"{d}/out/e.json"}},
      {"evaluate/crf_non_monotone", All(out_dir, BadCrf(1, 30, "0")), "evaluate",
       "-q crf {d}/crf.txt {b}/seq/truth/crf_true.txt --json {d}/out/e.json", 1, "{d}/crf.txt:{line}:",
       {"{d}/out/e.json"}},
      {"evaluate/crf_nan", All(out_dir, BadCrf(3, 10, "-nan")), "evaluate",
       "-q crf {d}/crf.txt {b}/seq/truth/crf_true.txt --json {d}/out/e.json", 1, "{d}/crf.txt:{line}:",
       {"{d}/out/e.json"}},
      {"evaluate/vignetting_wrong_size", All(out_dir, SmallExr), "evaluate",
       "-q vignetting {d}/v.exr {b}/seq/truth/vignetting_true.exr --json {d}/out/e.json", 1, "{d}/v.exr",
       {"{d}/out/e.json"}},
      {"evaluate/vignetting_truncated_exr", All(out_dir, TruncatedExr), "evaluate",
       "-q vignetting {d}/v.exr {b}/seq/truth/vignetting_true.exr --json {d}/out/e.json", 1, "{d}/v.exr",
       {"{d}/out/e.json"}},
      {"evaluate/stack_negative_exposure", All(CopyStack, out_dir, edit("stack.txt", 5, 1, "-2")), "evaluate",
       "-q stack {d}/stack.txt --crf {d}/crf_true.txt --json {d}/out/e.json", 1, "{d}/stack.txt:{line}:",
       {"{d}/out/e.json"}},
      {"evaluate/stack_truncated_png", All(CopyStack, out_dir, [](CaseContext& c) { Truncate(c.dir / "stack_01.png"); }),
       "evaluate", "-q stack {d}/stack.txt --crf {d}/crf_true.txt --json {d}/out/e.json", 1, "{d}/stack_01.png",
       {"{d}/out/e.json"}},
      {"evaluate/colour_truncated_ply",
       All(out_dir, [](CaseContext& c) { Copy(c.base / "model" / "model.ply", c.dir / "m.ply"); Truncate(c.dir / "m.ply"); }),
       "evaluate", "-q colour {d}/m.ply --truth builtin:office --sequence {b}/seq --json {d}/out/e.json", 1, "{d}/m.ply",
       {"{d}/out/e.json"}},
      {"evaluate/unwritable_json", All(Trajectories, FileInTheWay), "evaluate",
       "-q ate {d}/gt.txt {d}/est.txt --json {d}/file/e.json", 1, "{d}/file/e.json", {}},
      {"evaluate/disk_full_plots", Trajectories, "evaluate",
       "-q ate {d}/gt.txt {d}/est.txt --json {d}/e.json --plot {d}/plots", 1, "{d}/plots/",
       {"{d}/e.json", "{d}/plots"}, {}, 8},

      // ---- hdrslam-capture: a camera.yaml, response, vignetting map, trajectory, bracketed dir -> SEQDIR
      {"capture/zero_camera_size",
       [](CaseContext& c) {
         std::string yaml = ReadText(c.base / "camera.yaml");
         yaml.replace(yaml.find("height:"), yaml.find('\n', yaml.find("height:")) - yaml.find("height:"), "height: -1");
         WriteText(c.dir / "camera.yaml", yaml);
       },
       "capture", "-q --source synthetic:office --camera {d}/camera.yaml --duration 0.2 -o {d}/seq", 1,
       "{d}/camera.yaml", {"{d}/seq"}},
      {"capture/vignetting_wrong_size", SmallExr, "capture", cap_args + " --vignetting {d}/v.exr", 1, "{d}/v.exr",
       {"{d}/seq"}},
      {"capture/truncated_vignetting_exr", TruncatedExr, "capture", cap_args + " --vignetting {d}/v.exr", 1,
       "{d}/v.exr", {"{d}/seq"}},
      {"capture/non_monotone_response", BadCrf(2, 128, "0.001"), "capture", cap_args + " --response {d}/crf.txt", 1,
       "{d}/crf.txt:{line}:", {"{d}/seq"}},
      {"capture/trajectory_duplicate_timestamp", All(Trajectories, stamp_of("gt.txt", 4, 3)), "capture",
       cap_args + " --trajectory {d}/gt.txt", 1, "{d}/gt.txt:{line}:", {"{d}/seq"}},
      {"capture/trajectory_nan", All(Trajectories, edit("gt.txt", 2, 1, "nan")), "capture",
       cap_args + " --trajectory {d}/gt.txt", 1, "{d}/gt.txt:{line}:", {"{d}/seq"}},
      {"capture/zero_exposure", {}, "capture",
       "-q --source synthetic:office --camera {b}/camera.yaml --duration 0.2 --controller fixed --exposure 0 -o {d}/seq",
       2, "--exposure", {"{d}/seq"}},
      {"capture/missing_trajectory", {}, "capture", cap_args + " --trajectory {d}/none.txt", 2, "{d}/none.txt",
       {"{d}/seq"}},
      {"capture/disk_full",  // a recording keeps the frames written before the failure (docs/capture.md)
       {}, "capture", cap_args, 1, "{d}/seq/", {}, {}, 64,
       [](const CaseContext& c) {
         if (fs::exists(c.dir / "seq" / "rgb.txt")) {
           EXPECT_NO_THROW(ReadSequence(c.dir / "seq"));
         }
       }},
      // A start that fails before its first frame (the disk fills while the ground truth is written) removes what
      // it created: the directory it made, and in a directory that existed only its own entries.
      {"capture/disk_full_before_first_frame", {}, "capture", cap_args, 1, "{d}/seq", {"{d}/seq"}, {}, 1},
      {"capture/disk_full_before_first_frame_keeps_existing_files",
       [](CaseContext& c) {
         fs::create_directories(c.dir / "seq");
         WriteText(c.dir / "seq" / "notes.txt", "not the capture's\n");
       },
       "capture", cap_args, 1, "{d}/seq",
       {"{d}/seq/truth", "{d}/seq/camera.yaml", "{d}/seq/rgb", "{d}/seq/depth", "{d}/seq/exposure.txt"},
       {"{d}/seq/notes.txt"}, 1},
      {"capture/unwritable_output", FileInTheWay, "capture",
       "-q --source synthetic:office --camera {b}/camera.yaml --duration 0.2 --texel 0.03 -o {d}/file/seq", 1,
       "{d}/file/seq", {}},

      // ---- issue 19, items 6 and 8: absurd values, and sizes checked before anything of that size is allocated
      {"reconstruct/huge_exposure", All(CopySeq, edit("seq/exposure.txt", 5, 1, "1e308")), "reconstruct", rec_args, 1,
       "{d}/seq/exposure.txt:{line}: exposure_ms 1e+308 is outside the physical range", rec_outputs},
      {"reconstruct/tiny_exposure", All(CopySeq, edit("seq/exposure.txt", 3, 1, "1e-5")), "reconstruct", rec_args, 1,
       "{d}/seq/exposure.txt:{line}:", rec_outputs},
      {"reconstruct/huge_gain", All(CopySeq, edit("seq/exposure.txt", 4, 2, "1e6")), "reconstruct", rec_args, 1,
       "{d}/seq/exposure.txt:{line}: gain 1000000 is outside", rec_outputs},
      {"reconstruct/exposure_jump",  // 8000 ms among 8 ms frames: warned, naming the line, and reconstructed
       All(CopySeq, edit("seq/exposure.txt", 5, 1, "8000")), "reconstruct", "{d}/seq -o {d}/out", 0,
       "{d}/seq/exposure.txt:{line}: exposure 8000 ms", {"{d}/out.partial"}, {"{d}/out/report.json"}},
      {"crf/huge_exposure", All(CopyStack, out_dir, edit("stack.txt", 2, 1, "1e308")), "calibrate-crf", crf_args, 1,
       "{d}/stack.txt:{line}: exposure_ms 1e+308 is outside", crf_outputs},
      {"vignetting/long_exposure", All(CopyFlat, out_dir, edit("flat.txt", 3, 1, "61000")), "calibrate-vignetting",
       vig_args, 1, "{d}/flat.txt:{line}:", vig_outputs},
      {"reconstruct/constant_crf",  // every value 1: accepted before, every surfel came out one colour
       All(CopySeq,
           [](CaseContext& c) {
             std::string row;
             for (int i = 0; i < 256; ++i) row += i == 0 ? "1" : " 1";
             WriteText(c.dir / "crf.txt", "valid_range 1 254\n" + row + "\n" + row + "\n" + row + "\n");
             c.line = 2;
           }),
       "reconstruct", rec_args + " --crf {d}/crf.txt", 1, "{d}/crf.txt:{line}: row R does not increase", rec_outputs},
      {"export/merge_constant_crf",
       All(CopyStack, out_dir, [](CaseContext& c) {
         for (int level = 0; level < 256; ++level) c.line = SetField(c.dir / "crf_true.txt", 2, level, "0.5");
       }),
       "export", merge_args, 1, "{d}/crf_true.txt:{line}: row G does not increase", {"{d}/out/merged.exr"}},
      {"export/zero_normal_ply", PlyVertex(17, 3, {0.0f, 0.0f, 0.0f}), "export",
       "-q {d}/m.ply -o {d}/out --orbit 2 --camera {b}/camera.yaml", 1, "{d}/m.ply: vertex 17: zero normal",
       {"{d}/out", "{d}/out.partial"}},
      {"export/zero_radius_ply", PlyVertex(3, 6, {0.0f}), "export",
       "-q {d}/m.ply -o {d}/out --orbit 2 --camera {b}/camera.yaml", 1, "{d}/m.ply: vertex 3: radius 0",
       {"{d}/out", "{d}/out.partial"}},
      {"export/far_position_ply", PlyVertex(5, 1, {-3e7f}), "export",
       "-q {d}/m.ply -o {d}/out --orbit 2 --camera {b}/camera.yaml", 1, "{d}/m.ply: vertex 5: y = -30000000 m",
       {"{d}/out", "{d}/out.partial"}},
      {"evaluate/colour_zero_normal_ply", All(out_dir, PlyVertex(0, 3, {0.0f, 0.0f, 0.0f})), "evaluate",
       "-q colour {d}/m.ply --truth builtin:office --sequence {b}/seq --json {d}/out/e.json", 1,
       "{d}/m.ply: vertex 0: zero normal", {"{d}/out/e.json"}},
      {"export/huge_camera",  // OpenCV's "Failed to allocate" without a file name before
       CameraOfSize(1000000, 1000000), "export",
       "-q {b}/model/model.ply -o {d}/out --orbit 2 --camera {d}/camera.yaml", 1,
       "{d}/camera.yaml:{line}: key 'width' = 1000000 is beyond", {"{d}/out", "{d}/out.partial"}},
      {"capture/huge_camera", CameraOfSize(16000, 12000), "capture",
       "-q --source synthetic:office --camera {d}/camera.yaml --duration 0.2 -o {d}/seq", 1,
       "{d}/camera.yaml:", {"{d}/seq"}},
      {"reconstruct/png_declaring_16000x16000",  // skipped as the wrong size, from its header: no decode
       All(CopySeq, frame_file("seq/rgb.txt", 5,
                               [](const fs::path& p) { WriteText(p, testing::PngDeclaringSize(16000, 16000)); })),
       "reconstruct", "{d}/seq -o {d}/out", 0, "is 16000x16000 but the camera is 160x120", {"{d}/out.partial"},
       {"{d}/out/report.json"}},
      {"reconstruct/preload_png_declaring_16000x16000",
       All(CopySeq, frame_file("seq/depth.txt", 2,
                               [](const fs::path& p) { WriteText(p, testing::PngDeclaringSize(16000, 16000)); })),
       "reconstruct", "{d}/seq -o {d}/out --preload", 0, "is 16000x16000 but", {"{d}/out.partial"},
       {"{d}/out/report.json"}},
      {"crf/png_declaring_16000x16000",
       All(CopyStack, out_dir,
           [](CaseContext& c) { WriteText(c.dir / "stack_04.png", testing::PngDeclaringSize(16000, 16000)); }),
       "calibrate-crf", crf_args, 1, "{d}/stack_04.png: image is 16000x16000", crf_outputs},
  };
  return cases;
}

// Files a failed run must never leave: AtomicFile's hidden temporaries, OUTDIR.partial, a moved-aside OUTDIR.
std::vector<std::string> Leftovers(const fs::path& dir) {
  std::vector<std::string> found;
  for (const auto& entry : fs::recursive_directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    if (name.find(".tmp") != std::string::npos || name.find(".partial") != std::string::npos ||
        name.find(".replaced-") != std::string::npos)
      found.push_back(entry.path().string());
  }
  return found;
}

TEST(BadInput, EveryToolNamesTheCulpritAndLeavesNoOutput) {
  const Base base;
  const std::vector<BadInputCase> cases = Corpus();
  std::map<std::string, int> per_tool;
  for (const BadInputCase& c : cases) ++per_tool[c.tool];
  EXPECT_GE(cases.size(), 40u);
  TempDir work;
  for (const BadInputCase& test : cases) {
    SCOPED_TRACE(test.name);
    CaseContext c{base.dir.path(), work / std::string(test.name).replace(test.name.find('/'), 1, "_")};
    fs::create_directories(c.dir);
    try {
      if (test.setup) test.setup(c);
    } catch (const std::exception& e) {
      ADD_FAILURE() << "setup: " << e.what();
      continue;
    }
    const std::string args = Expand(test.args, c, true);
    testing::CommandResult run;
    if (test.file_size_limit_blocks > 0) {
      const std::string command = fmt::format("trap '' XFSZ; ulimit -f {}; exec '{}' {}", test.file_size_limit_blocks,
                                              (testing::ToolsDir() / ("hdrslam-" + test.tool)).string(), args);
      run = testing::RunShellCommand(command);
    } else {
      run = RunToolCommand(test.tool, args);
    }
    EXPECT_EQ(run.exit_code, test.exit_code) << test.tool << " " << args << "\n" << run.output;
    const std::string message = Expand(test.message, c, false);
    EXPECT_NE(run.output.find(message), std::string::npos) << "expected '" << message << "' in:\n" << run.output;
    for (const std::string& path : test.absent)
      EXPECT_FALSE(fs::exists(Expand(path, c, false))) << Expand(path, c, false) << " was left behind";
    for (const std::string& path : test.present)
      EXPECT_TRUE(fs::exists(Expand(path, c, false))) << Expand(path, c, false) << " is missing";
    EXPECT_EQ(Leftovers(c.dir), std::vector<std::string>{});
    if (test.check) test.check(c);
  }
  for (const auto& [tool, n] : per_tool) std::printf("%s: %d cases\n", tool.c_str(), n);
}

}  // namespace
}  // namespace hdrslam
