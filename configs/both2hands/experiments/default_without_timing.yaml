# The default recipe without timing bins or skip connections: the recipe of the model before the
# one the shipped model replaced. The experiments run on that recipe start from this
# file, so that each still trains what its notes measured (docs/notes/experiments.md).
base: default_without_skip.yaml
model:
  text_denoiser: {timing_bins: 0, timing_temperature: 1.0}
stage1:
  timing_loss: 0.0
stage2:
  timing_temperature: null
output_dir: runs/default_without_timing
