# The default recipe with the skip connection gated by sqrt(ᾱ_t) and guidance 2.5: the recipe of
# the model the shipped one replaced (docs/results.md, "previous model" rows). The experiments
# run before it start from this file, so that each still trains what its notes measured
# (docs/notes/experiments.md).
base: ../default.yaml
model:
  body_denoiser: {skip_detail_scale: null}
  text_denoiser: {skip_detail_scale: null}
  guidance: 2.5
output_dir: runs/default_sqrt_gate
