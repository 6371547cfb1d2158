# The default recipe with Wiener's gate on both denoisers' skip connections, started at
# s0 = 0.3: between the shipped gate (s = 1, hands stiller than the data) and
# default_wiener.yaml (s0 = 0.1, hands jerkier than the data); docs/notes/experiments.md,
# "Wiener's gate on the skip connection".
base: ../default.yaml
model:
  body_denoiser: {skip_detail_scale: 0.3}
  text_denoiser: {skip_detail_scale: 0.3}
output_dir: runs/default_wiener_s03
