# A 600-step stage-1 pilot of the default recipe with the noise schedule's signal-to-noise ratio
# multiplied by 4 (diffusion.snr_shift: 0.5), read against pilot_600.yaml
# (docs/notes/experiments.md).
base: pilot_600.yaml
model:
  diffusion: {snr_shift: 0.5}
output_dir: runs/exp/snr_shift05_600
