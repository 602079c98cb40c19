#include "hdrslam/slam/pose_graph.h"

#include <cmath>

#include <ceres/ceres.h>
#include <ceres/manifold.h>
#include <fmt/format.h>

#include "hdrslam/util/check_options.h"
#include "hdrslam/util/error.h"

namespace hdrslam {
namespace {

// The error of an edge: E = measured^-1 (T_from^-1 T_to); residual (t(E), 2 vec(q(E))) whitened by the square
// root of the information (2 vec(q) is the rotation vector to second order).
class EdgeCost {
 public:
  EdgeCost(const Eigen::Isometry3d& from_to, const Matrix6d& information)
      : measured_q_(from_to.rotation()), measured_t_(from_to.translation()),
        sqrt_information_(information.llt().matrixL().transpose()) {}

  template <typename T>
  bool operator()(const T* q_from_data, const T* t_from_data, const T* q_to_data, const T* t_to_data,
                  T* residual_data) const {
    const Eigen::Map<const Eigen::Quaternion<T>> q_from(q_from_data), q_to(q_to_data);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> t_from(t_from_data), t_to(t_to_data);
    const Eigen::Quaternion<T> q_from_inverse = q_from.conjugate();
    const Eigen::Quaternion<T> q_relative = q_from_inverse * q_to;
    const Eigen::Matrix<T, 3, 1> t_relative = q_from_inverse * (t_to - t_from);
    const Eigen::Quaternion<T> measured_inverse = measured_q_.conjugate().cast<T>();
    Eigen::Quaternion<T> q_error = measured_inverse * q_relative;
    if (q_error.w() < T(0)) q_error.coeffs() = -q_error.coeffs();  // the short way round
    const Eigen::Matrix<T, 3, 1> t_error = measured_inverse * (t_relative - measured_t_.cast<T>());
    Eigen::Matrix<T, 6, 1> residual;
    residual << t_error, T(2) * q_error.vec();
    Eigen::Map<Eigen::Matrix<T, 6, 1>> out(residual_data);
    out = sqrt_information_.cast<T>() * residual;
    return true;
  }

 private:
  Eigen::Quaterniond measured_q_;
  Eigen::Vector3d measured_t_;
  Matrix6d sqrt_information_;
};

}  // namespace

Matrix6d IsotropicInformation(double sigma_m, double sigma_deg) {
  HDRSLAM_CHECK(sigma_m > 0 && sigma_deg > 0, "pose-graph edge sigmas must be positive ({} m, {} deg)", sigma_m,
                sigma_deg);
  const double sigma_rad = sigma_deg * M_PI / 180.0;
  Vector6d diagonal;
  diagonal << Eigen::Vector3d::Constant(1.0 / (sigma_m * sigma_m)), Eigen::Vector3d::Constant(1.0 / (sigma_rad * sigma_rad));
  return diagonal.asDiagonal();
}

bool PoseGraphOptions::Check() const {
  HDRSLAM_CHECK_OPTION_FINITE_GT(PoseGraphOptions, loop_loss_scale, 0);
  HDRSLAM_CHECK_OPTION_GT(PoseGraphOptions, max_iterations, 0);
  return true;
}

std::string PoseGraphResult::BriefReport() const {
  return fmt::format("pose graph: cost {:.4g} -> {:.4g} in {} iterations{}", initial_cost, final_cost, iterations,
                     converged ? "" : " (not converged)");
}

int PoseGraph::AddNode(const Eigen::Isometry3d& world_from_camera) {
  poses_.push_back(world_from_camera);
  return num_nodes() - 1;
}

int PoseGraph::AddEdge(const PoseGraphEdge& edge) {
  HDRSLAM_CHECK(edge.from >= 0 && edge.from < num_nodes() && edge.to >= 0 && edge.to < num_nodes() &&
                    edge.from != edge.to,
                "pose graph: edge {} -> {} does not join two of its {} nodes", edge.from, edge.to, num_nodes());
  edges_.push_back(edge);
  return num_edges() - 1;
}

PoseGraphResult PoseGraph::Optimize(const PoseGraphOptions& options) {
  options.Check();
  PoseGraphResult result;
  if (num_nodes() < 2) {
    result.converged = true;
    return result;
  }
  std::vector<Eigen::Quaterniond> rotations(poses_.size());
  std::vector<Eigen::Vector3d> translations(poses_.size());
  for (std::size_t i = 0; i < poses_.size(); ++i) {
    rotations[i] = Eigen::Quaterniond(poses_[i].rotation()).normalized();
    translations[i] = poses_[i].translation();
  }
  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  ceres::EigenQuaternionManifold quaternion_manifold;
  ceres::CauchyLoss loop_loss(options.loop_loss_scale);
  for (const PoseGraphEdge& edge : edges_) {
    if (!edge.active) continue;
    auto* cost = new ceres::AutoDiffCostFunction<EdgeCost, 6, 4, 3, 4, 3>(new EdgeCost(edge.from_to, edge.information));
    problem.AddResidualBlock(cost, edge.kind == EdgeKind::kLoop ? &loop_loss : nullptr,
                             rotations[edge.from].coeffs().data(), translations[edge.from].data(),
                             rotations[edge.to].coeffs().data(), translations[edge.to].data());
  }
  for (std::size_t i = 0; i < poses_.size(); ++i) {
    if (!problem.HasParameterBlock(rotations[i].coeffs().data())) continue;  // a node without active edges
    problem.SetManifold(rotations[i].coeffs().data(), &quaternion_manifold);
    if (i == 0) {
      problem.SetParameterBlockConstant(rotations[i].coeffs().data());
      problem.SetParameterBlockConstant(translations[i].data());
    }
  }
  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  solver_options.max_num_iterations = options.max_iterations;
  solver_options.num_threads = 1;  // small problems; the result must not depend on threads
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);
  result.converged = summary.termination_type == ceres::CONVERGENCE;
  result.iterations = static_cast<int>(summary.iterations.size());
  result.initial_cost = summary.initial_cost;
  result.final_cost = summary.final_cost;
  for (std::size_t i = 0; i < poses_.size(); ++i) {
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.linear() = rotations[i].normalized().toRotationMatrix();
    pose.translation() = translations[i];
    poses_[i] = pose;
  }
  return result;
}

namespace {
Vector6d EdgeResidual(const PoseGraphEdge& edge, const std::vector<Eigen::Isometry3d>& poses) {
  const Eigen::Isometry3d error = edge.from_to.inverse() * (poses[edge.from].inverse() * poses[edge.to]);
  const Eigen::AngleAxisd rotation(error.rotation());
  Vector6d residual;
  residual << error.translation(), rotation.angle() * rotation.axis();
  return residual;
}
}  // namespace

double PoseGraph::EdgeChi(int index) const {
  const PoseGraphEdge& e = edge(index);
  const Vector6d r = EdgeResidual(e, poses_);
  return std::sqrt(std::max(0.0, r.dot(e.information * r)));
}

void PoseGraph::EdgeError(int index, double* translation_m, double* rotation_deg) const {
  const Vector6d r = EdgeResidual(edge(index), poses_);
  *translation_m = r.head<3>().norm();
  *rotation_deg = r.tail<3>().norm() * 180.0 / M_PI;
}

}  // namespace hdrslam
