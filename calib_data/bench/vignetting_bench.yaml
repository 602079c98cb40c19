%YAML:1.0
# Vignetting benchmark (tests/bench/vignetting_bench.cc): synthetic flat-field frames from
# lib/hdrslam/sim/flat_field.h. True map: V = (1 + k1 rho^2 + k2 rho^4)(1 + non_radial n(u)), normalised to
# max 1, rho = anisotropic distance from an off-centre point over the half-diagonal; R and B differ from G in
# k1 (x (1 -+ channel_spread)) and centre. Lighting per frame: gain in [min_gain, max_gain], per-channel tint,
# a linear gradient of min..max relative change across the longer side, its direction turning with the frame
# index (+ jitter), and now and then a soft shadow blob. Response: the built-in gamma-knee model.
# Noise: electrons at the peak (shot, Poisson ~ Gaussian) and read noise. Everything fixed for comparable runs.
width: 640
height: 480
num_frames: 24
response: gamma-knee
k1: -0.36
k2: -0.06
channel_spread: 0.06
centre_x: 0.04
centre_y: -0.03
channel_centre_shift: 0.01
aspect: 1.06
non_radial: 0.015
min_gradient: 0.10
max_gradient: 0.20
direction_jitter_rad: 0.25
min_gain: 0.85
max_gain: 1.15
light_tint: 0.03
shadow_probability: 0.15
shadow_depth: 0.3
shadow_radius_px: 40.0
min_exposure_ms: 8.0
max_exposure_ms: 16.0
peak_level: 215.0
peak_electrons: 6000.0
read_noise_electrons: 5.0
seed: 7
max_rms_error: 0.01   # the quality bar: per-pixel RMS relative error per channel
