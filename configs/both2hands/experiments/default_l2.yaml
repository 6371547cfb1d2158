# The default recipe with squared velocity and acceleration terms in stage 1 at weight 3 (the
# best of the 600-step pilots on `val`); stage 2 unchanged. Trained and not shipped: on `val` its
# gate was within noise of the default's and its sequence score lower (docs/notes/experiments.md).
base: default_without_timing.yaml
stage1:
  temporal_norm: l2
  velocity_loss: 3.0
  acceleration_loss: 3.0
output_dir: runs/default_l2
