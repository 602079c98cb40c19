// Ceres cost functors of the Debevec-Malik response fit (Debevec & Malik 1997; the paper's section 2.2).
#pragma once

#include <vector>

#include <ceres/ceres.h>

namespace hdrslam {

// Data term of a sample: weight * (log E_s + log t_j - sum_I p_I g(I)). A sample is one pixel (a single level,
// p = 1: exactly Debevec-Malik's w(I) (log E_i + log t_j - g(I_ij))) or a group of pixels of equal irradiance
// whose members hit levels I with fractions p_I at exposure t_j; with weight sqrt(members) * w the squared
// residual equals the sum of the members' squared residuals up to a constant. Parameter blocks: log E_s,
// then g(I) for each level term (all of size 1). Linear, so the Jacobian is written out.
class CrfDataCost : public ceres::CostFunction {
 public:
  CrfDataCost(double weight, double log_exposure, std::vector<double> fractions)
      : weight_(weight), log_exposure_(log_exposure), fractions_(std::move(fractions)) {
    set_num_residuals(1);
    mutable_parameter_block_sizes()->assign(1 + fractions_.size(), 1);
  }

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    double mean_g = 0.0;
    for (std::size_t k = 0; k < fractions_.size(); ++k) mean_g += fractions_[k] * parameters[1 + k][0];
    residuals[0] = weight_ * (parameters[0][0] + log_exposure_ - mean_g);
    if (jacobians) {
      if (jacobians[0]) jacobians[0][0] = weight_;
      for (std::size_t k = 0; k < fractions_.size(); ++k)
        if (jacobians[1 + k]) jacobians[1 + k][0] = -weight_ * fractions_[k];
    }
    return true;
  }

 private:
  double weight_;
  double log_exposure_;
  std::vector<double> fractions_;
};

// Smoothness prior: weight * (g(I-1) - 2 g(I) + g(I+1)), the second difference of the log inverse response.
struct CrfSmoothnessCost {
  explicit CrfSmoothnessCost(double weight) : weight(weight) {}

  template <typename T>
  bool operator()(const T* const previous, const T* const current, const T* const next, T* residual) const {
    residual[0] = T(weight) * (previous[0] - T(2.0) * current[0] + next[0]);
    return true;
  }

  static ceres::CostFunction* Create(double weight) {
    return new ceres::AutoDiffCostFunction<CrfSmoothnessCost, 1, 1, 1, 1>(new CrfSmoothnessCost(weight));
  }

  double weight;
};

}  // namespace hdrslam
