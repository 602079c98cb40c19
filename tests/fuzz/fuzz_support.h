// Shared by the fuzz targets (tests/fuzz/fuzz_*.cc): the readers take paths, so each input is written to a file
// in a per-process scratch directory first; multi-file inputs (a sequence directory) are split into sections.
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include <spdlog/spdlog.h>

#include "hdrslam/io/camera.h"
#include "hdrslam/io/ply.h"
#include "hdrslam/util/error.h"

namespace hdrslam::fuzz {

// Image files the fixture directory holds (empty: the readers only check that they exist), named by the seeds.
inline const std::vector<std::string>& FixtureImages() {
  static const std::vector<std::string> names = {"rgb/1.png", "rgb/2.png", "rgb/3.png",
                                                 "depth/1.png", "depth/2.png", "depth/3.png"};
  return names;
}
// The separator line between the sections of a multi-file input.
inline constexpr std::string_view kSectionSeparator = "%%";

// hdrslam-fuzz-PID under the temporary directory ($TMPDIR; scripts/fuzz points it at a tmpfs), removed at exit.
class Scratch {
 public:
  static const std::filesystem::path& Dir() {
    static const Scratch scratch;
    return scratch.dir_;
  }

 private:
  Scratch() : dir_(std::filesystem::temp_directory_path() / ("hdrslam-fuzz-" + std::to_string(::getpid()))) {
    std::filesystem::create_directories(dir_);
    spdlog::set_level(spdlog::level::off);  // every other input draws a warning; they cost time and say nothing
  }
  ~Scratch() {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  std::filesystem::path dir_;
};

inline std::filesystem::path WriteFile(const std::filesystem::path& path, std::string_view bytes) {
  std::filesystem::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.close();
  if (!out) throw std::runtime_error("fuzz harness: cannot write " + path.string());  // not the reader's fault
  return path;
}

// Writes the input to Scratch::Dir()/name.
inline std::filesystem::path WriteInput(const std::string& name, const std::uint8_t* data, std::size_t size) {
  return WriteFile(Scratch::Dir() / name, std::string_view(reinterpret_cast<const char*>(data), size));
}

// Splits the input at lines that are exactly kSectionSeparator; the last of `max_sections` takes the rest.
inline std::vector<std::string_view> SplitSections(const std::uint8_t* data, std::size_t size,
                                                   std::size_t max_sections) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  std::vector<std::string_view> sections;
  std::size_t begin = 0, line = 0;
  while (sections.size() + 1 < max_sections && line <= text.size()) {
    const std::size_t end = std::min(text.find('\n', line), text.size());
    if (text.substr(line, end - line) == kSectionSeparator) {
      sections.push_back(text.substr(begin, line - begin));
      begin = std::min(end + 1, text.size());
    }
    if (end == text.size()) break;
    line = end + 1;
  }
  sections.push_back(text.substr(begin));
  return sections;
}

// Writes the sections to the files named in order; files without a section are removed (absent, not empty).
inline void WriteSections(const std::filesystem::path& dir, const std::vector<std::string_view>& sections,
                          const std::vector<std::string>& names) {
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (i < sections.size()) {
      WriteFile(dir / names[i], sections[i]);
    } else {
      std::error_code ec;
      std::filesystem::remove(dir / names[i], ec);
    }
  }
}

// A tetrahedron: the fixture's mesh.ply, and a seed.
inline PlyMesh TetrahedronMesh() {
  PlyMesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  mesh.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  return mesh;
}

// Scratch::Dir()/fixture: the fixture images, a valid camera.yaml and mesh.ply, made once per process. The
// multi-file targets write their sections beside them.
inline const std::filesystem::path& FixtureDir() {
  static const std::filesystem::path dir = [] {
    const std::filesystem::path d = Scratch::Dir() / "fixture";
    for (const std::string& name : FixtureImages()) WriteFile(d / name, "");
    WriteCameraYaml(d / "camera.yaml", TumCameraPreset("fr1"));
    WritePlyMesh(d / "mesh.ply", TetrahedronMesh());
    return d;
  }();
  return dir;
}

// Runs a reader: success and hdrslam::Error (bad input, reported with the file) are the expected outcomes.
// Anything else (another exception, a crash, a sanitizer report, a hang) is a finding.
// HDRSLAM_FUZZ_VERBOSE=1 prints each reader's message (to check that a seed reads, or what an input hits).
template <typename F>
void Expect(F&& read) {
  static const bool verbose = std::getenv("HDRSLAM_FUZZ_VERBOSE") != nullptr;
  try {
    read();
    if (verbose) std::fprintf(stderr, "read ok\n");
  } catch (const Error& e) {
    if (verbose) std::fprintf(stderr, "hdrslam::Error: %s\n", e.what());
  }
}

}  // namespace hdrslam::fuzz
