%YAML:1.0
# Loop-closure benchmark (tests/bench/loop_bench.cc, issue 23): the simulated office on an orbit that comes back
# over its start (angular_speed_deg_s x frames / fps > 360 degrees: the last frames revisit the first), with
# drift-inducing input: the camera's auto exposure without its log (the pipeline estimates every exposure),
# depth noise scaled up from the Kinect-like default, and motion blur. Fixed here so runs are comparable.
#   path_seed: the path's breathing and hand jitter, and the sensor noise
#   depth_noise_scale: multiplies DepthNoiseOptions' sigma_base_m and sigma_quadratic_per_m
#   fixed_exposure_ms: the auto-exposure controller's first exposure
#   throughput_runs: repeated timed runs of the on/off pair; medians reported
#   splice_at, splice_frames, splice_back: the splice run (issue 23 item 6): frames 0..splice_at-1, then
#     splice_frames frames of the cavity scene, then the circuit again from frame splice_at - splice_back (the
#     camera moved 48 degrees and 0.33 m while the foreign frames played); loop closure (relocalisation) on
scene: office
width: 320
height: 240
frames: 600
fps: 30
angular_speed_deg_s: 24.0
jitter_deg: 0.5
path_seed: 11
response: gamma-knee
vignetting: builtin
texel_m: 0.02
min_exposure_ms: 0.1
max_exposure_ms: 33.0
fixed_exposure_ms: 8.0
depth_noise_scale: 2.0
motion_blur: 1
throughput_runs: 1
splice_at: 300
splice_frames: 5
splice_back: 60
