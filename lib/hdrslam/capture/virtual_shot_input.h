// A virtual camera's shot as the pipeline's input: how tests, benchmarks and tools feed the simulator to
// DenseSlam (capture/ is the layer that knows both sim/ and slam/).
#pragma once

#include "hdrslam/io/camera.h"
#include "hdrslam/sim/virtual_camera.h"
#include "hdrslam/slam/frame.h"

namespace hdrslam {

// Frame `index` from `shot` with the exposure and gain the camera actually used; `camera` gives the depth scale
// (the shot's depth is in camera.depth_scale units).
RgbdInput RgbdInputFromShot(const VirtualShot& shot, int index, const CameraInfo& camera);

}  // namespace hdrslam
