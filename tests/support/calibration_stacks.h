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

}  // namespace hdrslam::testing
