# A 600-step stage-1 pilot of the default recipe (docs/notes/experiments.md): no stage two, so the
# exported model's output is its text branch. The yardstick the temporal-norm pilot is read against.
base: default_without_timing.yaml
stage1:
  steps: 600
stage2:
  steps: 0
output_dir: runs/exp/pilot_600
