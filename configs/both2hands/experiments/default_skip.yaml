# The default recipe with both denoisers' skip connection (model.*.skip_connection): each
# predicts x0 as sqrt(ᾱ_t) x_t + sqrt(1 - ᾱ_t) F, so the noisy input passes through at low noise.
# The text denoiser's output smoothing goes (a smoothed F could not cancel the frame-to-frame
# alternation the skip path carries). Why: the default model's x0 error is the same from
# t = 0 to t = 500, so a nearly clean input comes out as far from itself as a half-noised one
# (docs/notes/experiments.md, "The denoisers could not pass their input through").
base: ../default.yaml
model:
  body_denoiser: {skip_connection: true}
  text_denoiser: {skip_connection: true, output_smoothing: 0}
output_dir: runs/default_skip
