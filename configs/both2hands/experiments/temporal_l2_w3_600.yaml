# The squared-terms pilot at a third of the weight: the crossover at an error of about 0.17, so
# that more of a transition's change goes uncharged (docs/notes/experiments.md).
base: temporal_l2_600.yaml
stage1:
  velocity_loss: 3.0
  acceleration_loss: 3.0
output_dir: runs/exp/temporal_l2_w3_600
