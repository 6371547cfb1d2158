# The default recipe with the noise schedule's signal-to-noise ratio multiplied by 4
# (diffusion.snr_shift: 0.5): the only 600-step pilot whose samples of one text stayed as varied
# as the default's (docs/notes/experiments.md), trained at full length to see whether they stay
# varied where the default's do not.
base: default_without_timing.yaml
model:
  diffusion: {snr_shift: 0.5}
output_dir: runs/default_snr_shift05
