// hdrslam-evaluate mesh: a mesh of hdrslam-export mesh against the simulator's truth (eval/mesh_evaluation.h).
#pragma once

#include <CLI/CLI.hpp>

#include "evaluate_cli.h"

namespace hdrslam {

// Adds the `mesh` subcommand, bound to cli.first (the mesh), cli.colour (truth, sequence, poses, camera),
// cli.mesh_options and cli.seen_options.
void AddEvaluateMeshCommand(CLI::App& app, EvaluateCli& cli);

// Reads the mesh and the truth, scores the mesh; the report's table and JSON (docs/evaluate.md).
EvaluationReport EvaluateMeshCommand(const EvaluateCli& cli);

}  // namespace hdrslam
