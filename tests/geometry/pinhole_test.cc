#include "hdrslam/geometry/pinhole.h"

#include <random>

#include <gtest/gtest.h>

namespace hdrslam {
namespace {

// TUM fr1's published distortion: strong enough that ignoring it moves corner pixels by several pixels.
const std::array<double, 5> kFr1 = {0.2624, -0.9531, -0.0054, 0.0026, 1.1633};

TEST(PinholeCamera, ProjectBackprojectRoundTripWithDistortion) {
  const PinholeCamera camera(517.3, 516.5, 318.6, 255.3, kFr1);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(10, 630), v(10, 470), z(0.5, 4.0);
  for (int i = 0; i < 200; ++i) {
    const double pu = u(rng), pv = v(rng), pz = z(rng);
    const Eigen::Vector3d point = camera.Backproject(pu, pv, pz);
    EXPECT_NEAR(point.z(), pz, 1e-12);
    const Eigen::Vector2d pixel = camera.Project(point);
    EXPECT_NEAR(pixel.x(), pu, 1e-6);
    EXPECT_NEAR(pixel.y(), pv, 1e-6);
  }
}

TEST(PinholeCamera, DistortionMatters) {
  const PinholeCamera distorted(517.3, 516.5, 318.6, 255.3, kFr1), ideal(517.3, 516.5, 318.6, 255.3);
  const Eigen::Vector3d corner_ray = ideal.Backproject(10, 10, 1.0);
  EXPECT_GT((distorted.Project(corner_ray) - Eigen::Vector2d(10, 10)).norm(), 3.0);
  // The principal point is fixed under any distortion; without distortion the model is the plain pinhole.
  EXPECT_NEAR((distorted.Project({0, 0, 2}) - Eigen::Vector2d(318.6, 255.3)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((ideal.Project({0.5, -0.25, 2}) - Eigen::Vector2d(318.6 + 517.3 * 0.25, 255.3 - 516.5 * 0.125)).norm(),
              0.0, 1e-12);
}

}  // namespace
}  // namespace hdrslam
