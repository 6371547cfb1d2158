# The previous model's recipe (default_sqrt_gate.yaml) with Wiener's gate on both denoisers' skip
# connections (skip_detail_scale): the path is shut where the noise outgrows a detail of
# deviation s, one s per hand joint and feature, learned from 0.1 (about the text denoiser's
# error on a clean input, docs/notes/experiments.md, "The denoisers could not pass their input
# through").
base: default_sqrt_gate.yaml
model:
  body_denoiser: {skip_detail_scale: 0.1}
  text_denoiser: {skip_detail_scale: 0.1}
output_dir: runs/default_wiener
