%YAML:1.0
# Reconstruction benchmark (tests/bench/reconstruct_bench.cc, issue 4 section 4): the simulated office through
# the synthetic source's virtual camera on its built-in hand-held path. Fixed here so runs are comparable.
scene: office
width: 640
height: 480
frames: 300
fps: 30
path_seed: 7              # the hand-held path and the sensor noise
response: gamma-knee      # the virtual camera's true CRF (the pipeline rectifies with it)
vignetting: builtin
texel_m: 0.01             # the baked lighting's sample spacing
min_exposure_ms: 0.1      # camera and controller limits
max_exposure_ms: 33.0     # the controller's cap (motion blur)
fixed_exposure_ms: 8.0    # the fixed-exposure run (and the initial request of map and auto)
throughput_runs: 3        # repeated timed runs over preloaded frames; medians reported
