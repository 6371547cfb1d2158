# The replaced recipe (default_wiener_s03.yaml) with the skip connection gated by sqrt(ᾱ_t) and
# guidance 2.5: the recipe of the model before it. The experiments run before that model start
# from this file, so that each still trains what its notes measured (docs/notes/experiments.md).
base: default_wiener_s03.yaml
model:
  body_denoiser: {skip_detail_scale: null}
  text_denoiser: {skip_detail_scale: null}
  guidance: 2.5
output_dir: runs/default_sqrt_gate
