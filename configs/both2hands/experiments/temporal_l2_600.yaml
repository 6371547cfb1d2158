# The 600-step pilot with squared (MDM's) velocity and acceleration terms instead of absolute
# ones (docs/notes/experiments.md). The weight puts the crossover, where both norms charge a
# change alike, at an error of 0.05 (normalised units): 1 / (2 × 0.05).
base: pilot_600.yaml
stage1:
  temporal_norm: l2
  velocity_loss: 10.0
  acceleration_loss: 10.0
output_dir: runs/exp/temporal_l2_600
