%YAML:1.0
# CRF benchmark (tests/bench/crf_bench.cc): synthetic exposure stacks of a static scene, one per response
# shape. Curves are hdrslam's analytic models (lib/hdrslam/radiometry/response_models.h): y = f(x),
# level = round(255 y). Each channel has its own parameters (a: exposure scale, b: contrast/gamma/compression,
# c: knee slope ratio or range, knee: knee position in y). Noise: electrons at level 128 (shot noise,
# Poisson ~ Gaussian) and read noise (electrons). Everything here is fixed so runs are comparable.
width: 640
height: 480
num_exposures: 24
min_exposure_ms: 0.25
max_exposure_ms: 320.0
min_irradiance: 0.002
max_irradiance: 5.0
tint: 0.25
# levels over which the max error is measured
error_levels: [5, 250]
stacks:
  # S-shaped toe and shoulder
  - name: film-s-curve
    shape: s-curve
    a: [1.0, 1.0, 1.0]
    b: [1.65, 1.6, 1.54]
    c: [1.0, 1.0, 1.0]
    knee: [0.8, 0.8, 0.8]
    mid_grey_electrons: 2000.0
    read_noise_electrons: 4.0
    seed: 11
  # gamma 2.2 with a knee at 75% where the slope drops 3x
  - name: gamma-knee
    shape: gamma-knee
    a: [4.0, 4.0, 4.0]
    b: [2.27, 2.2, 2.11]
    c: [3.0, 3.0, 3.0]
    knee: [0.75, 0.75, 0.75]
    mid_grey_electrons: 2000.0
    read_noise_electrons: 4.0
    seed: 12
  # strongly compressive, log-like
  - name: compressive
    shape: compressive
    a: [1.0, 1.0, 1.0]
    b: [62.0, 60.0, 57.6]
    c: [8.0, 8.0, 8.0]
    knee: [0.8, 0.8, 0.8]
    mid_grey_electrons: 2000.0
    read_noise_electrons: 4.0
    seed: 13
