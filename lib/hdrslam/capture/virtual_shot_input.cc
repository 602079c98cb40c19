#include "hdrslam/capture/virtual_shot_input.h"

namespace hdrslam {

RgbdInput RgbdInputFromShot(const VirtualShot& shot, int index, const CameraInfo& camera) {
  RgbdInput input;
  input.index = index;
  input.timestamp = shot.timestamp;
  input.rgb = shot.rgb;
  input.depth = shot.depth;
  input.depth_scale = camera.depth_scale;
  input.exposure_ms = shot.exposure_ms;
  input.gain = shot.gain;
  return input;
}

}  // namespace hdrslam
