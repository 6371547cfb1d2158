# The previous model's recipe (default_sqrt_gate.yaml) with Wiener's gate (skip_detail_scale,
# from 0.1) on the text denoiser's skip connection, added before its temporal layer
# (skip_smoothed), so that the layer smooths what the path passes as it smooths the network's
# output; the body denoiser keeps the sqrt(ᾱ) gate.
# Why: with the gate on both denoisers and the path after the layer
# (experiments/default_wiener.yaml) the hands were jerkier than the data
# (docs/notes/experiments.md, "Wiener's gate on the skip connection").
base: default_sqrt_gate.yaml
model:
  text_denoiser: {skip_detail_scale: 0.1, skip_smoothed: true}
output_dir: runs/default_wiener_smoothed
