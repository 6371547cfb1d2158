# Blender experiment (docs/results.md, quality gate): the default's residual blender
# (model.blender.residual: text) trained for 3,000 stage-2 steps instead of 750. Only stage 2
# differs: train it with --init-from a default run saved at the end of stage 1.
base: default_without_timing.yaml
stage2:
  steps: 3000
output_dir: runs/exp/R
