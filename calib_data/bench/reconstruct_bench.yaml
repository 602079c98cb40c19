%YAML:1.0
# Reconstruction benchmark (tests/bench/reconstruct_bench.cc, issue 4 section 4): the simulated office through
# the synthetic source's virtual camera on its built-in hand-held path. Fixed here so runs are comparable.
#   path_seed: the hand-held path and the sensor noise
#   response: the virtual camera's true CRF (the pipeline rectifies with it)
#   texel_m: the baked lighting's sample spacing
#   min/max_exposure_ms: camera and controller limits (the maximum bounds motion blur)
#   fixed_exposure_ms: the fixed-exposure run, and the initial request of the map and auto controllers
#   throughput_runs: repeated timed runs over preloaded frames; medians reported
scene: office
width: 640
height: 480
frames: 300
fps: 30
path_seed: 7
response: gamma-knee
vignetting: builtin
texel_m: 0.01
min_exposure_ms: 0.1
max_exposure_ms: 33.0
fixed_exposure_ms: 8.0
throughput_runs: 3
