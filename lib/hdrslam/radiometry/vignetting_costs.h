// Ceres cost functors of the vignetting calibration (vignetting_calibration.h): every model is written in the
// log domain of eq. (1) linearised by the CRF, log(U(I) / t) = log V(u) + log(t-free scene terms).
#pragma once

#include <ceres/ceres.h>

namespace hdrslam {

// Flat field, one cell c of one frame k, one channel:
//   log obs_kc = log V_c + log a_k + log(1 + bx_k x_c + by_k y_c)
// obs_kc = robust mean of U(I) / t over the cell, (x_c, y_c) its centre in normalised image coordinates
// ([-0.5, 0.5] along the longer side). frame = {log a_k, bx_k, by_k}: gain and lighting gradient of frame k.
struct FlatFieldCellCost {
  FlatFieldCellCost(double log_obs, double x, double y, double inv_sigma)
      : log_obs_(log_obs), x_(x), y_(y), inv_sigma_(inv_sigma) {}

  template <typename T>
  bool operator()(const T* log_v, const T* frame, T* residual) const {
    const T tilt = T(1.0) + frame[1] * x_ + frame[2] * y_;
    if (tilt <= T(0.0)) return false;  // a gradient this steep is not a flat field
    residual[0] = (T(log_obs_) - log_v[0] - frame[0] - ceres::log(tilt)) * inv_sigma_;
    return true;
  }

  static ceres::CostFunction* Create(double log_obs, double x, double y, double inv_sigma) {
    return new ceres::AutoDiffCostFunction<FlatFieldCellCost, 1, 1, 3>(
        new FlatFieldCellCost(log_obs, x, y, inv_sigma));
  }

 private:
  double log_obs_, x_, y_, inv_sigma_;
};

// Gauge of the flat-field fit: V (1 + g.u) with gradients b_k - g explains the data as well as V with b_k
// (exactly to first order), and s V with gains a_k / s exactly. Pins mean_k(log a_k) = 0 and
// mean_k(b_k) = 0: the camera is turned so that the lighting gradient points in all directions of the image.
struct FlatFieldGaugeCost {
  FlatFieldGaugeCost(int num_frames, double weight) : num_frames_(num_frames), weight_(weight) {}

  template <typename T>
  bool operator()(T const* const* frames, T* residual) const {
    T sum[3] = {T(0.0), T(0.0), T(0.0)};
    for (int k = 0; k < num_frames_; ++k)
      for (int i = 0; i < 3; ++i) sum[i] += frames[k][i];
    for (int i = 0; i < 3; ++i) residual[i] = sum[i] * (weight_ / num_frames_);
    return true;
  }

  static ceres::CostFunction* Create(int num_frames, double weight) {
    auto* cost = new ceres::DynamicAutoDiffCostFunction<FlatFieldGaugeCost, 4>(
        new FlatFieldGaugeCost(num_frames, weight));
    for (int k = 0; k < num_frames; ++k) cost->AddParameterBlock(3);
    cost->SetNumResiduals(3);
    return cost;
  }

 private:
  int num_frames_;
  double weight_;
};

// Scene mode, one observation of surface point p at image position u in a frame (eq. (1) inverted):
//   log(U(I(u)) / (t gain)) = log L_p + log V(u),
// log V(u) bilinear in the four grid nodes around u with weights (1-fx)(1-fy), fx(1-fy), (1-fx)fy, fx fy.
struct SceneObservationCost {
  SceneObservationCost(double log_obs, double fx, double fy, double inv_sigma)
      : log_obs_(log_obs), fx_(fx), fy_(fy), inv_sigma_(inv_sigma) {}

  template <typename T>
  bool operator()(const T* log_radiance, const T* v00, const T* v10, const T* v01, const T* v11,
                  T* residual) const {
    const T log_v = (1.0 - fx_) * (1.0 - fy_) * v00[0] + fx_ * (1.0 - fy_) * v10[0] +
                    (1.0 - fx_) * fy_ * v01[0] + fx_ * fy_ * v11[0];
    residual[0] = (T(log_obs_) - log_radiance[0] - log_v) * inv_sigma_;
    return true;
  }

  static ceres::CostFunction* Create(double log_obs, double fx, double fy, double inv_sigma) {
    return new ceres::AutoDiffCostFunction<SceneObservationCost, 1, 1, 1, 1, 1, 1>(
        new SceneObservationCost(log_obs, fx, fy, inv_sigma));
  }

 private:
  double log_obs_, fx_, fy_, inv_sigma_;
};

// Smoothness prior on the log V grid: the second difference of three consecutive nodes along a row or a
// column, v_prev - 2 v + v_next, divided by its expected size (a curvature bound times spacing^2).
struct SecondDifferenceCost {
  explicit SecondDifferenceCost(double inv_sigma) : inv_sigma_(inv_sigma) {}

  template <typename T>
  bool operator()(const T* prev, const T* mid, const T* next, T* residual) const {
    residual[0] = (prev[0] - 2.0 * mid[0] + next[0]) * inv_sigma_;
    return true;
  }

  static ceres::CostFunction* Create(double inv_sigma) {
    return new ceres::AutoDiffCostFunction<SecondDifferenceCost, 1, 1, 1, 1>(new SecondDifferenceCost(inv_sigma));
  }

 private:
  double inv_sigma_;
};

// Radial polynomial model for comparison (the classic parametric vignetting of [9] in the paper):
//   V(r) = s (1 + k1 r^2 + k2 r^4 + k3 r^6),  r = |u - centre| / half-diagonal,
// fitted to the nonparametric map as a relative residual (V_model - V_map) / V_map.
// params = {s, cx, cy, k1, k2, k3}, cx, cy in pixels.
struct RadialVignettingCost {
  RadialVignettingCost(double x, double y, double value, double inv_half_diagonal)
      : x_(x), y_(y), value_(value), inv_half_diagonal_(inv_half_diagonal) {}

  template <typename T>
  bool operator()(const T* params, T* residual) const {
    const T dx = (x_ - params[1]) * inv_half_diagonal_;
    const T dy = (y_ - params[2]) * inv_half_diagonal_;
    const T r2 = dx * dx + dy * dy;
    const T model = params[0] * (1.0 + r2 * (params[3] + r2 * (params[4] + r2 * params[5])));
    residual[0] = (model - value_) / value_;
    return true;
  }

  static ceres::CostFunction* Create(double x, double y, double value, double inv_half_diagonal) {
    return new ceres::AutoDiffCostFunction<RadialVignettingCost, 1, 6>(
        new RadialVignettingCost(x, y, value, inv_half_diagonal));
  }

 private:
  double x_, y_, value_, inv_half_diagonal_;
};

}  // namespace hdrslam
