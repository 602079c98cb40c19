%YAML:1.0
# CRF benchmark (tests/bench/crf_bench.cc): synthetic exposure stacks of a static scene, one per response
# curve. Curves are hdrslam's analytic models (lib/hdrslam/radiometry/response_models.h): y = f(x),
# level = round(255 y), x = exposure time (ms) x irradiance. Each channel has its own parameters (a: exposure
# scale, i.e. the channel's sensitivity or white-balance gain; b: contrast / gamma / compression / shoulder
# steepness; c: knee slope ratio, range or toe asymmetry; knee: knee position in y). Noise: electrons at
# level 128 (shot noise) and read noise (electrons). A stack may give its own `exposures_ms` (ms, increasing)
# instead of the geometric series below; `quick: 1` marks the subset `crf_bench --quick` runs. Everything is
# fixed so runs are comparable. The curve families are the bench's own; the fit has no basis built from them.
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
  # --- film S-curves (symmetric toe and shoulder, y = 1 / (1 + x^-b)) ---
  - { name: film-s-curve, shape: s-curve, a: [1.0, 1.0, 1.0], b: [1.65, 1.6, 1.54], c: [1.0, 1.0, 1.0],
      knee: [0.8, 0.8, 0.8], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 11, quick: 1 }
  - { name: s-soft, shape: s-curve, a: [1.0, 1.0, 1.0], b: [1.0, 0.97, 0.93], c: [1.0, 1.0, 1.0],
      knee: [0.8, 0.8, 0.8], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 21 }
  - { name: s-hard, shape: s-curve, a: [1.0, 1.0, 1.0], b: [2.7, 2.6, 2.45], c: [1.0, 1.0, 1.0],
      knee: [0.8, 0.8, 0.8], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 22 }
  # white balance: blue 2.5x less sensitive, so its shoulder is reached where red and green are saturated
  - { name: s-wb-blue, shape: s-curve, a: [0.8, 1.0, 2.5], b: [1.6, 1.6, 1.6], c: [1.0, 1.0, 1.0],
      knee: [0.8, 0.8, 0.8], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 23, quick: 1 }
  # --- film with toe and shoulder of their own steepness (y = (1 + x^-b)^-c) ---
  - { name: film-long-toe, shape: film, a: [1.0, 1.0, 1.0], b: [1.25, 1.2, 1.15], c: [2.0, 2.0, 2.0],
      knee: [0.8, 0.8, 0.8], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 24 }
  - { name: film-hard-shoulder, shape: film, a: [1.0, 1.0, 1.0], b: [3.1, 3.0, 2.9], c: [0.6, 0.6, 0.6],
      knee: [0.8, 0.8, 0.8], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 25 }
  - { name: film-soft-shoulder, shape: film, a: [1.0, 1.0, 1.0], b: [0.9, 0.9, 0.85], c: [1.6, 1.5, 1.5],
      knee: [0.8, 0.8, 0.8], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 26 }
  - { name: film-steep-sparse, shape: film, a: [0.9, 1.0, 2.4], b: [4.0, 4.0, 3.8], c: [0.45, 0.45, 0.4],
      knee: [0.8, 0.8, 0.8], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 27, quick: 1 }
  - { name: film-sparse-blue, shape: film, a: [0.8, 1.0, 3.0], b: [2.6, 2.5, 2.4], c: [1.0, 1.0, 0.9],
      knee: [0.8, 0.8, 0.8], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 28 }
  - { name: film-channels, shape: film, a: [1.0, 1.0, 1.3], b: [1.4, 1.8, 2.4], c: [1.2, 1.0, 0.8],
      knee: [0.8, 0.8, 0.8], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 29 }
  - { name: film-low-light, shape: film, a: [1.0, 1.0, 1.0], b: [1.8, 1.75, 1.7], c: [1.3, 1.3, 1.3],
      knee: [0.8, 0.8, 0.8], mid_grey_electrons: 400.0, read_noise_electrons: 8.0, seed: 30 }
  # --- gamma 1.6-2.8 with knees (g = x^(1/b); above the knee the slope drops by c) ---
  - { name: gamma-knee, shape: gamma-knee, a: [4.0, 4.0, 4.0], b: [2.27, 2.2, 2.11], c: [3.0, 3.0, 3.0],
      knee: [0.75, 0.75, 0.75], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 12, quick: 1 }
  - { name: gamma-1.6-knee, shape: gamma-knee, a: [4.0, 4.0, 4.0], b: [1.65, 1.6, 1.55], c: [2.0, 2.0, 2.0],
      knee: [0.8, 0.8, 0.8], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 31 }
  - { name: gamma-1.8-knee, shape: gamma-knee, a: [4.0, 4.0, 4.0], b: [1.85, 1.8, 1.75], c: [4.0, 4.0, 4.0],
      knee: [0.85, 0.85, 0.85], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 32 }
  - { name: gamma-2.4-knee, shape: gamma-knee, a: [4.0, 4.0, 4.0], b: [2.45, 2.4, 2.35], c: [2.0, 2.0, 2.0],
      knee: [0.7, 0.7, 0.7], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 33 }
  - { name: gamma-2.8-knee, shape: gamma-knee, a: [4.0, 4.0, 4.0], b: [2.85, 2.8, 2.75], c: [6.0, 6.0, 6.0],
      knee: [0.9, 0.9, 0.9], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 34 }
  - { name: gamma-2.0-hard-knee, shape: gamma-knee, a: [4.0, 4.0, 4.0], b: [2.0, 2.0, 2.0], c: [1.3, 1.3, 1.3],
      knee: [0.95, 0.95, 0.95], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 35 }
  - { name: gamma-knee-wb, shape: gamma-knee, a: [3.0, 4.0, 8.0], b: [2.2, 2.2, 2.2], c: [3.0, 3.0, 3.0],
      knee: [0.75, 0.75, 0.75], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 36 }
  - { name: gamma-channels, shape: gamma-knee, a: [4.0, 4.0, 4.0], b: [1.8, 2.2, 2.6], c: [2.0, 3.0, 4.0],
      knee: [0.8, 0.75, 0.7], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 37 }
  # --- sRGB and linear (clipped at the top, no shoulder) ---
  - { name: srgb, shape: srgb, a: [4.1, 4.0, 3.85], b: [1.0, 1.0, 1.0], c: [1.0, 1.0, 1.0],
      knee: [0.8, 0.8, 0.8], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 38, quick: 1 }
  - { name: srgb-wb, shape: srgb, a: [2.5, 4.0, 7.0], b: [1.0, 1.0, 1.0], c: [1.0, 1.0, 1.0],
      knee: [0.8, 0.8, 0.8], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 39 }
  - { name: linear, shape: linear, a: [4.1, 4.0, 3.85], b: [1.0, 1.0, 1.0], c: [1.0, 1.0, 1.0],
      knee: [0.8, 0.8, 0.8], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 40 }
  # --- log curves (y = log(1 + b x / a) / log(1 + b c)) ---
  - { name: compressive, shape: compressive, a: [1.0, 1.0, 1.0], b: [62.0, 60.0, 57.6], c: [8.0, 8.0, 8.0],
      knee: [0.8, 0.8, 0.8], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 13, quick: 1 }
  - { name: log-mild, shape: compressive, a: [1.0, 1.0, 1.0], b: [10.5, 10.0, 9.5], c: [8.0, 8.0, 8.0],
      knee: [0.8, 0.8, 0.8], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 41 }
  - { name: log-strong, shape: compressive, a: [1.0, 1.0, 1.0], b: [210.0, 200.0, 190.0], c: [20.0, 20.0, 20.0],
      knee: [0.8, 0.8, 0.8], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 42 }
  - { name: log-wb, shape: compressive, a: [0.6, 1.0, 1.8], b: [60.0, 60.0, 60.0], c: [8.0, 8.0, 8.0],
      knee: [0.8, 0.8, 0.8], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 43 }
  - { name: log-channels, shape: compressive, a: [1.0, 1.0, 1.0], b: [30.0, 60.0, 120.0], c: [6.0, 8.0, 10.0],
      knee: [0.8, 0.8, 0.8], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 44 }
  # --- non-geometric exposure series ---
  # nominal shutter speeds 1/4000 .. 1/4 s (1/60, 1/30, 1/15 are not powers of 2 of 1/4000)
  - { name: s-curve-shutter, shape: s-curve, a: [1.0, 1.0, 1.0], b: [1.65, 1.6, 1.54], c: [1.0, 1.0, 1.0],
      knee: [0.8, 0.8, 0.8], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 45, quick: 1,
      exposures_ms: [0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.667, 33.333, 66.667, 125.0, 250.0] }
  # irregular steps, as an auto-bracketing camera or a hand-set series gives
  - { name: gamma-knee-irregular, shape: gamma-knee, a: [4.0, 4.0, 4.0], b: [2.27, 2.2, 2.11], c: [3.0, 3.0, 3.0],
      knee: [0.75, 0.75, 0.75], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 46,
      exposures_ms: [0.25, 0.4, 0.9, 1.3, 2.5, 3.2, 6.0, 10.0, 13.0, 25.0, 40.0, 60.0, 100.0, 160.0, 320.0] }
  - { name: log-irregular, shape: compressive, a: [1.0, 1.0, 1.0], b: [62.0, 60.0, 57.6], c: [8.0, 8.0, 8.0],
      knee: [0.8, 0.8, 0.8], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 47,
      exposures_ms: [0.3, 0.7, 1.1, 2.9, 4.0, 9.5, 15.0, 33.0, 47.0, 110.0, 180.0, 300.0] }
  - { name: film-sparse-irregular, shape: film, a: [0.8, 1.0, 3.0], b: [2.6, 2.5, 2.4], c: [1.0, 1.0, 0.9],
      knee: [0.8, 0.8, 0.8], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 48,
      exposures_ms: [0.25, 0.6, 1.0, 2.2, 5.0, 7.5, 16.0, 30.0, 50.0, 120.0, 320.0] }
  # a photographer's 2 EV bracket: 6 frames, 4x apart
  - { name: srgb-bracket-2ev, shape: srgb, a: [4.1, 4.0, 3.85], b: [1.0, 1.0, 1.0], c: [1.0, 1.0, 1.0],
      knee: [0.8, 0.8, 0.8], mid_grey_electrons: 2000.0, read_noise_electrons: 4.0, seed: 49,
      exposures_ms: [0.3125, 1.25, 5.0, 20.0, 80.0, 320.0] }
