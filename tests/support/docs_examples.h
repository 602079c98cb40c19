// Examples quoted verbatim from docs/formats.md, shared by the tests that check the readers against the page.
#pragma once

namespace hdrslam::testing {

// docs/formats.md, section camera.yaml.
inline constexpr const char* kDocCameraYaml = R"(%YAML:1.0
---
width: 640
height: 480
fx: 517.3
fy: 516.5
cx: 318.6
cy: 255.3
depth_scale: 5000.
k1: 0.2624
k2: -0.9531
p1: -0.0054
p2: 0.0026
k3: 1.1633
crf: calib/camera.crf.txt
vignetting: calib/vignetting.exr
)";

}  // namespace hdrslam::testing
