// hdrslam-export mesh: its flags, bound to MeshExportOptions, and its run (docs/export.md "Mesh").
#pragma once

#include <filesystem>
#include <string>

#include <CLI/CLI.hpp>

#include "hdrslam/export/mesh_export.h"

namespace hdrslam {

struct ExportMeshCli {
  CLI::App* command = nullptr;
  std::filesystem::path model, output;
  MeshExportOptions options;
  std::string tonemap = "exposure";
  int texture_size = 0;  // --texture: 0 = no texture
  std::string charts = "normals";
  std::filesystem::path render_poses, camera;
};

// Adds the `mesh` subcommand to `app`.
void AddExportMeshCommand(CLI::App& app, ExportMeshCli& cli);

// Validates the parsed flags (before any file is read), exports, logs the result; returns the exit code.
int RunExportMesh(ExportMeshCli& cli);

}  // namespace hdrslam
