// Procedural solid textures (scene.h Texture): evaluated in the shape's object frame, so a texture sticks to
// its object and needs no parametrisation. Shared by the scene's shading and its tests.
#pragma once

#include <Eigen/Core>

#include "hdrslam/sim/scene.h"

namespace hdrslam {

// The texture factor in [1 - contrast, 1] at `p_object` (metres, object frame). Deterministic in the seed.
// kStripes and kMarks depend on x and y only (a 2D pattern extruded along the object's z axis).
double TextureFactor(const Texture& texture, const Eigen::Vector3d& p_object);

// Fractal value noise in [0, 1]: 3 octaves of a hashed lattice, base wavelength 1 (exposed for tests).
double FractalValueNoise(const Eigen::Vector3d& p, std::uint64_t seed);

}  // namespace hdrslam
