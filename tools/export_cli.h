// hdrslam-export's flags: the model export's options and the merge subcommand's files.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "hdrslam/export/hdr_merge.h"
#include "hdrslam/export/model_export.h"

namespace hdrslam {

struct ExportCli {
  std::filesystem::path model, output, camera;
  ExportOptions options;
  bool ply = false, exr = false, preview = false, ascii = false, exr_float = false;
  std::string tonemap = "exposure";
  std::vector<std::string> states;
  std::vector<float> box;
  std::vector<double> pose, up;

  CLI::App* merge = nullptr;  // the merge subcommand
  HdrMergeFiles merge_files;
  std::string merge_unit = "ms";
};

// The model export's flags on `app`, and the merge subcommand.
void AddExportOptions(CLI::App& app, ExportCli& cli);

// cli.options filled from the parsed flags and validated (ExportOptions::Check), before any file is read.
void FinishExportOptions(ExportCli& cli);

}  // namespace hdrslam
