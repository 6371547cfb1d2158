# The default recipe with squared temporal terms in stage 1, the acceleration term weighted more
# than the velocity term (velocity 1, acceleration 3), trained on generator 2.1.0's benchmark
# (tremor at the real captures' level); stage 2 unchanged. The full-length run with both terms
# squared at weight 3 skipped transitions (docs/notes/experiments.md): the velocity term is the
# one that charges a fast transition, the acceleration term the one that charges jitter.
# Trained and not shipped: on `val` its gate was within noise of the default's and its sequence
# score lower; it, too, skipped transitions (docs/notes/experiments.md).
base: default_without_timing.yaml
stage1:
  temporal_norm: l2
  acceleration_loss: 3.0        # velocity_loss stays the default's 1.0
output_dir: runs/default_accel
