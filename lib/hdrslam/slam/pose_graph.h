// A pose graph of keyframes for loop closure: nodes are camera-to-world poses, edges relative poses
// (from_camera <- to_camera) with 6x6 information matrices over (translation in metres, rotation vector in
// radians), expressed in the `from` camera. Optimised with Ceres on SE(3) (a unit quaternion manifold per node
// plus its translation); the first node is held fixed, so the world frame (e.g. --world groundtruth) stays where
// tracking put it. Loop edges carry a robust loss (Cauchy) on their whitened residual, so one wrong loop edge
// cannot bend the graph; odometry edges are plain least squares.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace hdrslam {

using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

enum class EdgeKind { kOdometry, kLoop };

struct PoseGraphEdge {
  int from = 0, to = 0;                 // node indices
  Eigen::Isometry3d from_to = Eigen::Isometry3d::Identity();  // measured from_camera <- to_camera
  Matrix6d information = Matrix6d::Identity();  // over (t [m], rotation vector [rad]) in the from camera
  EdgeKind kind = EdgeKind::kOdometry;
  bool active = true;                   // inactive edges are kept (reported) but not optimised
};

// The information of an edge with independent isotropic errors: sigma_m in translation, sigma_deg in rotation.
Matrix6d IsotropicInformation(double sigma_m, double sigma_deg);

struct PoseGraphOptions {
  double loop_loss_scale = 3.0;  // Cauchy scale on a loop edge's whitened residual (standard deviations)
  int max_iterations = 100;
  bool Check() const;  // throws hdrslam::Error naming the field
};

struct PoseGraphResult {
  bool converged = false;
  int iterations = 0;
  double initial_cost = 0, final_cost = 0;
  std::string BriefReport() const;
};

class PoseGraph {
 public:
  int AddNode(const Eigen::Isometry3d& world_from_camera);  // returns its index
  int AddEdge(const PoseGraphEdge& edge);                    // returns its index; throws for unknown nodes
  void SetEdgeActive(int edge, bool active) { edges_.at(edge).active = active; }

  // Optimises the node poses from their current values (node 0 fixed). Throws hdrslam::Error for bad options.
  PoseGraphResult Optimize(const PoseGraphOptions& options = {});

  // The whitened residual of `edge` at the current poses: sqrt(r^T I r), in standard deviations; and its error
  // split into translation (m) and rotation (deg).
  double EdgeChi(int edge) const;
  void EdgeError(int edge, double* translation_m, double* rotation_deg) const;

  int num_nodes() const { return static_cast<int>(poses_.size()); }
  int num_edges() const { return static_cast<int>(edges_.size()); }
  const Eigen::Isometry3d& pose(int node) const { return poses_.at(node); }
  void set_pose(int node, const Eigen::Isometry3d& pose) { poses_.at(node) = pose; }
  const std::vector<Eigen::Isometry3d>& poses() const { return poses_; }
  const PoseGraphEdge& edge(int index) const { return edges_.at(index); }

 private:
  std::vector<Eigen::Isometry3d> poses_;
  std::vector<PoseGraphEdge> edges_;
};

}  // namespace hdrslam
