// hdrslam-export: a surfel model (model.ply of hdrslam-reconstruct) -> a tonemapped PLY for other tools, EXR
// renders with HDR radiance, depth, normals, confidence and saturation, and PNG previews (docs/export.md).
#include <iostream>

#include <spdlog/spdlog.h>

#include "export_cli.h"
#include "export_mesh_cli.h"
#include "hdrslam/export/hdr_merge.h"
#include "hdrslam/io/camera.h"
#include "hdrslam/util/interrupt.h"
#include "tool_common.h"

int main(int argc, char** argv) {
  using namespace hdrslam;
  CLI::App app{"Export an HDR surfel model (model.ply of hdrslam-reconstruct, docs/formats.md \"Surfel PLY\"):\n"
               "  hdrslam-export MODEL.ply -o OUTDIR [--poses TUM.txt | --pose ... | --orbit N] [--ply] [--exr] "
               "[--preview] [--tonemap OP]\n"
               "  hdrslam-export mesh MODEL.ply -o OUTDIR [--voxel M] [--min-weight W] [--texture SIZE]   (mesh.ply; "
               "mesh.obj + texture.exr/png with --texture; docs/export.md)\n"
               "OUTDIR receives model.ply (tonemapped red green blue + linear radiance), views.txt (the render "
               "poses, TUM), view_NNN.exr (R G B linear radiance, Z metres, normal.X/Y/Z world frame, confidence, "
               "saturation eq. 5) and view_NNN_{OP,saturation,confidence}.png previews (docs/export.md). With none "
               "of --ply, --exr, --preview all are written. All files appear together at the end, or none."};
  ToolContext context;
  AddCommonOptions(app, context);
  ExportCli cli;
  AddExportOptions(app, cli);
  ExportMeshCli mesh;
  AddExportMeshCommand(app, mesh);
  ExportOptions& options = cli.options;
  return RunTool(app, context, argc, argv, [&] { FinishExportOptions(cli); }, [&] {
    if (cli.merge->parsed()) {
      const HdrMergeResult result = MergeExposureStackToExr(cli.merge_files, std::cin);
      spdlog::info("{}; wrote {}", result.BriefReport(), cli.merge_files.output.string());
      return 0;
    }
    if (mesh.command->parsed()) return RunExportMesh(mesh);
    if (cli.model.empty()) throw CLI::RequiredError("MODEL");
    if (cli.output.empty()) throw CLI::RequiredError("--output");
    if (!cli.camera.empty()) {
      const CameraInfo info = ReadCameraYaml(cli.camera);
      options.intrinsics = {info.width, info.height, static_cast<float>(info.fx), static_cast<float>(info.fy),
                            static_cast<float>(info.cx), static_cast<float>(info.cy)};
    }
    options.stop = InstallInterruptFlag();  // Ctrl-C: stop at the next view, remove the partial output, exit 130
    // Its errors name their files; an allocation failure (a huge --camera) names the model.
    const ExportResult result =
        RethrowNamingFile(cli.model, [&] { return ExportModel(cli.model, cli.output, options); },
                          FileNaming::kAllocationFailures);
    spdlog::info("{}", result.BriefReport());
    spdlog::info("wrote {}", cli.output.string());
    return 0;
  });
}
