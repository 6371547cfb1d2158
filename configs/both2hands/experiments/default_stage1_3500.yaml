# The shipped recipe (../default.yaml) with stage one trained twice as long (3,500 steps instead
# of 1,750): the shipped recipe's stage-1 loss was still falling at its last step, and its
# training took about half of the hour the default model may take on this CPU
# (docs/notes/experiments.md, "Stage one trained twice as long").
base: ../default.yaml
stage1:
  steps: 3500
output_dir: runs/default_stage1_3500
