# The default recipe with both denoisers' skip connection (model.*.skip_connection): each adds
# sqrt(ᾱ_t) S(x_t) to its x0 prediction, S a linear decoding of the noisy tokens' embedding
# started at zero, so that at low noise the detail of x_t can pass through. Why: the default
# model's x0 error is the same from t = 0 to t = 500, and at t = 0 its prediction holds a third of
# the clean hands' frame-to-frame detail (scripts/denoiser_noise_levels.py;
# docs/notes/experiments.md, "The denoisers could not pass their input through").
base: ../default.yaml
model:
  body_denoiser: {skip_connection: true}
  text_denoiser: {skip_connection: true}
output_dir: runs/default_skip
