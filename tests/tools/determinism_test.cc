// Determinism (issue 7): the same inputs and seed give byte-identical outputs across runs and thread counts
// (--threads 1 twice, 2, and 3, more threads than this 2-core CI machine has cores): hdrslam-reconstruct's
// model.ply and trajectory.txt, hdrslam-calibrate-crf's crf.txt, hdrslam-calibrate-vignetting's EXR and
// hdrslam-export's PLY and EXR renders, with SOURCE_DATE_EPOCH fixing the provenance dates. The JSON reports'
// timings (and the output names they quote) differ by design and are compared without them (docs/hardening.md).
#include <gtest/gtest.h>

#include <functional>
#include <string>
#include <vector>

#include <cstdlib>

#include <nlohmann/json.hpp>

#include "hdrslam/io/camera.h"
#include "support/test_support.h"

namespace hdrslam {
namespace {
namespace fs = std::filesystem;
using testing::Quote;
using testing::ReadText;
using testing::RunToolCommand;
using testing::TempDir;

// The thread counts of every comparison: two runs with one thread (run to run), then two and three threads.
const std::vector<int> kThreads = {1, 1, 2, 3};

// Runs `tool` with `args(k)` (k = the run's index) and `--threads kThreads[k]`, and returns the contents of
// `outputs(k)` per run; the files of every run must equal the first run's, byte for byte.
void ExpectIdentical(const std::string& tool, const std::function<std::string(int)>& args,
                     const std::function<std::vector<fs::path>(int)>& outputs) {
  std::vector<std::string> reference;
  for (std::size_t k = 0; k < kThreads.size(); ++k) {
    const int run_index = static_cast<int>(k);
    const auto run = RunToolCommand(tool, "-q --threads " + std::to_string(kThreads[k]) + " " + args(run_index));
    ASSERT_EQ(run.exit_code, 0) << tool << " " << args(run_index) << "\n" << run.output;
    const std::vector<fs::path> files = outputs(run_index);
    for (std::size_t f = 0; f < files.size(); ++f) {
      ASSERT_TRUE(fs::is_regular_file(files[f])) << files[f];
      std::string bytes = ReadText(files[f]);
      if (files[f].extension() == ".json") {
        nlohmann::json report = nlohmann::json::parse(bytes);
        for (const char* key : {"output", "seconds", "solve_seconds", "total_seconds"}) report.erase(key);
        bytes = report.dump();
      }
      EXPECT_GT(bytes.size(), 0u) << files[f];
      if (k == 0) {
        reference.push_back(bytes);
      } else {
        EXPECT_TRUE(bytes == reference[f]) << files[f].filename() << " of " << tool << " with --threads "
                                           << kThreads[k] << " differs from the first run's (--threads 1)";
      }
    }
  }
}

// The tools run as children of the test and inherit it: the dates in crf.txt and the EXR headers.
void FixProvenanceDate() { ::setenv("SOURCE_DATE_EPOCH", "1700000000", 1); }

TEST(Determinism, ReconstructAndExportGiveTheSameBytesForAnyThreadCount) {
  FixProvenanceDate();
  TempDir dir;
  const fs::path camera = dir / "camera.yaml";
  WriteCameraYaml(camera, testing::ScaledCamera(160, 120));
  const fs::path seq = dir / "seq";
  // 1 s of the hand-held office at 15 frames/s: enough for surfels to become stable, merge and be removed.
  const auto capture = RunToolCommand("capture", "-q --source synthetic:office --camera " + Quote(camera) +
                                                     " --duration 1 --fps 15 --texel 0.03 --controller auto -o " +
                                                     Quote(seq));
  ASSERT_EQ(capture.exit_code, 0) << capture.output;
  auto out = [&](int k) { return dir / ("out" + std::to_string(k)); };
  ExpectIdentical(
      "reconstruct", [&](int k) { return Quote(seq) + " --world groundtruth -o " + Quote(out(k)); },
      [&](int k) { return std::vector<fs::path>{out(k) / "model.ply", out(k) / "trajectory.txt"}; });
  // The same for the LDR baseline (its own colour path) with every surfel written.
  auto ldr = [&](int k) { return dir / ("ldr" + std::to_string(k)); };
  ExpectIdentical(
      "reconstruct", [&](int k) { return Quote(seq) + " --color ldr --all -o " + Quote(ldr(k)); },
      [&](int k) { return std::vector<fs::path>{ldr(k) / "model.ply", ldr(k) / "trajectory.txt"}; });
  // hdrslam-export of one model: the tonemapped PLY and two EXR renders.
  auto exported = [&](int k) { return dir / ("export" + std::to_string(k)); };
  ExpectIdentical(
      "export",
      [&](int k) {
        return Quote(out(0) / "model.ply") + " --ply --exr --orbit 2 --camera " + Quote(camera) + " -o " +
               Quote(exported(k));
      },
      [&](int k) {
        return std::vector<fs::path>{exported(k) / "model.ply", exported(k) / "view_000.exr",
                                     exported(k) / "view_001.exr", exported(k) / "views.txt"};
      });
}

TEST(Determinism, CalibrationsGiveTheSameBytesForAnyThreadCount) {
  FixProvenanceDate();
  TempDir dir;
  // A CRF stack (a flat target of known irradiance) and flat-field frames, both small.
  auto simulate = [&](const std::string& what, const fs::path& output) {
    const auto run = RunToolCommand("capture", "-q simulate " + what + " -o " + Quote(output));
    ASSERT_EQ(run.exit_code, 0) << run.output;
  };
  simulate("crf-stack --width 160 --height 120 --exposures 12", dir / "stack");
  simulate("flat-field --width 160 --height 120 --frames 10", dir / "flat");
  auto crf = [&](int k) { return dir / ("crf" + std::to_string(k) + ".txt"); };
  ExpectIdentical(
      "calibrate-crf",
      [&](int k) {
        return Quote(dir / "stack" / "stack.txt") + " -o " + Quote(crf(k)) + " --report " + Quote(crf(k).string() + ".json");
      },
      [&](int k) { return std::vector<fs::path>{crf(k), crf(k).string() + ".json"}; });
  auto vignetting = [&](int k) { return dir / ("vignetting" + std::to_string(k) + ".exr"); };
  auto report = [&](int k) { return dir / ("vignetting" + std::to_string(k) + ".json"); };
  ExpectIdentical(
      "calibrate-vignetting",
      [&](int k) {
        return "flat-field " + Quote(dir / "flat" / "flat.txt") + " --crf " + Quote(dir / "flat" / "crf.txt") +
               " -o " + Quote(vignetting(k)) + " --report " + Quote(report(k));
      },
      [&](int k) { return std::vector<fs::path>{vignetting(k), report(k)}; });
}

}  // namespace
}  // namespace hdrslam
