%YAML:1.0
# The paper's third experiment (figure 6): the dark-cavity scene (a white washing-machine front with a dark drum
# opening under a bright light) through the synthetic source's virtual camera on its built-in hand-held path,
# reconstructed by tests/bench/reconstruct_bench with and without the map-aware controller. Same camera and
# limits as reconstruct_bench.yaml; fewer frames (the scene is small). Keys as there.
scene: cavity
width: 640
height: 480
frames: 150
fps: 30
path_seed: 7
response: gamma-knee
vignetting: builtin
texel_m: 0.01
min_exposure_ms: 0.1
max_exposure_ms: 33.0
fixed_exposure_ms: 8.0
throughput_runs: 1
