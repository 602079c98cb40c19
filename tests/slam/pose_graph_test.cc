// The pose graph: a synthetic loop of keyframes whose odometry drifts (a fixed bias per edge plus noise) is
// corrected by loop edges to within the loop edges' noise; one injected wrong loop edge (1 m and 30 degrees
// off) is absorbed by the Cauchy loss, the ATE staying within 10% of the run without it; node 0 stays fixed.
#include "hdrslam/slam/pose_graph.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "hdrslam/geometry/rigid.h"

namespace hdrslam {
namespace {

constexpr int kNodes = 60;
constexpr double kRadius = 2.0;  // metres

Eigen::Isometry3d TruePose(int i) {
  const double angle = 2 * M_PI * i / kNodes;
  const Eigen::Vector3d position(kRadius * std::cos(angle), 0.1 * std::sin(3 * angle), kRadius * std::sin(angle));
  return LookAt(position, Eigen::Vector3d::Zero(), Eigen::Vector3d(0, -1, 0));
}

Eigen::Isometry3d Perturb(const Eigen::Isometry3d& pose, double sigma_m, double sigma_rad, std::mt19937& rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  Vector6d xi;
  for (int k = 0; k < 3; ++k) xi(k) = sigma_m * normal(rng);  // Exp: translation first
  for (int k = 3; k < 6; ++k) xi(k) = sigma_rad * normal(rng);
  return pose * Exp(xi);
}

double Ate(const PoseGraph& graph) {
  double sum = 0;
  for (int i = 0; i < graph.num_nodes(); ++i)
    sum += (graph.pose(i).translation() - TruePose(i).translation()).squaredNorm();
  return std::sqrt(sum / graph.num_nodes());
}

constexpr double kOdometrySigmaM = 0.004, kOdometrySigmaDeg = 0.2;
constexpr double kLoopSigmaM = 0.002, kLoopSigmaDeg = 0.1;

// Odometry with a bias of 2 mm and 0.1 degree per edge (what frame-to-model tracking drifts by), chained into
// the initial poses; loops from the last 8 nodes to the first 8, measured with kLoop* noise.
PoseGraph DriftedLoop(std::mt19937& rng) {
  PoseGraph graph;
  Eigen::Isometry3d chained = TruePose(0);
  Vector6d bias;
  bias << 0.002, 0, 0, 0, 0.1 * M_PI / 180, 0;
  graph.AddNode(chained);
  for (int i = 1; i < kNodes; ++i) {
    const Eigen::Isometry3d truth = TruePose(i - 1).inverse() * TruePose(i);
    const Eigen::Isometry3d measured = Perturb(truth * Exp(bias), 0.001, 0.0005, rng);
    chained = chained * measured;
    graph.AddNode(chained);
    graph.AddEdge({i - 1, i, measured, IsotropicInformation(kOdometrySigmaM, kOdometrySigmaDeg), EdgeKind::kOdometry});
  }
  for (int k = 0; k < 8; ++k) {
    const int from = kNodes - 8 + k, to = k;
    const Eigen::Isometry3d truth = TruePose(from).inverse() * TruePose(to);
    graph.AddEdge({from, to, Perturb(truth, kLoopSigmaM, kLoopSigmaDeg * M_PI / 180, rng),
                   IsotropicInformation(kLoopSigmaM, kLoopSigmaDeg), EdgeKind::kLoop});
  }
  return graph;
}

TEST(PoseGraph, LoopEdgesCorrectDrift) {
  std::mt19937 rng(23);
  PoseGraph graph = DriftedLoop(rng);
  const double drifted = Ate(graph);
  ASSERT_GT(drifted, 0.05);  // the drift the loop must correct
  const PoseGraphResult result = graph.Optimize();
  EXPECT_TRUE(result.converged) << result.BriefReport();
  EXPECT_LT(result.final_cost, result.initial_cost);
  const double corrected = Ate(graph);
  // The residual odometry bias spreads over the loop: well under the drift, within a few odometry sigmas.
  EXPECT_LT(corrected, 0.2 * drifted) << drifted << " -> " << corrected;
  EXPECT_LT(corrected, 3 * kOdometrySigmaM * std::sqrt(kNodes / 4.0));
  EXPECT_TRUE(graph.pose(0).isApprox(TruePose(0), 1e-12));  // the anchor
  for (int e = 0; e < graph.num_edges(); ++e) {
    if (graph.edge(e).kind != EdgeKind::kLoop) continue;
    EXPECT_LT(graph.EdgeChi(e), 6.0) << "edge " << e;
  }
}

TEST(PoseGraph, WrongLoopEdgeIsAbsorbed) {
  std::mt19937 rng(23);
  PoseGraph clean = DriftedLoop(rng);
  rng.seed(23);
  PoseGraph polluted = DriftedLoop(rng);
  Vector6d wrong;
  wrong << 1.0, 0, 0, 0, 30 * M_PI / 180, 0;
  const int from = kNodes / 2, to = 5;
  const int bad = polluted.AddEdge({from, to, TruePose(from).inverse() * TruePose(to) * Exp(wrong),
                                    IsotropicInformation(kLoopSigmaM, kLoopSigmaDeg), EdgeKind::kLoop});
  clean.Optimize();
  polluted.Optimize();
  const double clean_ate = Ate(clean), polluted_ate = Ate(polluted);
  EXPECT_LT(polluted_ate, 1.1 * clean_ate) << clean_ate << " vs " << polluted_ate;
  EXPECT_GT(polluted.EdgeChi(bad), 100.0);  // left unexplained: what the loop check rejects
  double translation_m = 0, rotation_deg = 0;
  polluted.EdgeError(bad, &translation_m, &rotation_deg);
  EXPECT_GT(translation_m, 0.5);

  // Without the robust loss the same edge bends the graph: the test can tell the two apart.
  PoseGraph bent = polluted;
  for (int e = 0; e < bent.num_edges(); ++e) bent.SetEdgeActive(e, true);
  PoseGraphOptions squared;
  squared.loop_loss_scale = 1e6;
  bent.Optimize(squared);
  EXPECT_GT(Ate(bent), 2 * clean_ate);
}

TEST(PoseGraph, RejectsBadEdgesAndOptions) {
  PoseGraph graph;
  graph.AddNode(Eigen::Isometry3d::Identity());
  EXPECT_THROW(graph.AddEdge({0, 1, Eigen::Isometry3d::Identity(), Matrix6d::Identity(), EdgeKind::kOdometry}),
               std::exception);
  PoseGraphOptions options;
  options.loop_loss_scale = 0;
  EXPECT_THROW(options.Check(), std::exception);
  EXPECT_THROW(IsotropicInformation(0, 1), std::exception);
}

}  // namespace
}  // namespace hdrslam
