// The small simulated exposure stack the CRF tests share: 160x120, 14 exposures (the simulator's default range
// and noise, sim/calibration_stack.h), one seed per test that wants its own scene.
#pragma once

#include <cstdint>

#include "hdrslam/sim/calibration_stack.h"

namespace hdrslam::testing {

inline StackSimulationOptions SmallCrfStack(std::uint64_t seed = 1) {
  StackSimulationOptions options;
  options.width = 160;
  options.height = 120;
  options.num_exposures = 14;
  options.seed = seed;
  return options;
}

// A steep film shoulder, blue 2.4x less sensitive (white balance; crf_bench's film-steep-sparse): blue reaches its
// top levels mostly where red and green are overexposed, so under the all-channel saturation mask its top 30 levels
// get about 1% of its observations.
inline CameraResponseModel SparseShoulderModel() {
  CameraResponseModel model;
  const double a[3] = {0.9, 1.0, 2.4}, b[3] = {4.0, 4.0, 3.8}, c[3] = {0.45, 0.45, 0.4};
  for (int ch = 0; ch < 3; ++ch) model.channels[ch] = {ResponseShape::kFilm, a[ch], b[ch], c[ch], 0.8};
  return model;
}

}  // namespace hdrslam::testing
