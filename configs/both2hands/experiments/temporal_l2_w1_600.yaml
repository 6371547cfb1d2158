# The squared-terms pilot at a tenth of the weight: the crossover at an error of 0.5
# (docs/notes/experiments.md).
base: temporal_l2_600.yaml
stage1:
  velocity_loss: 1.0
  acceleration_loss: 1.0
output_dir: runs/exp/temporal_l2_w1_600
