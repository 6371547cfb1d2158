# Stage-2 ablation of the default recipe: the paper's "w/o hand projection" (the blender reads the
# text branch's local hands x_T, not X_T projected onto the body). Its blender is the paper's
# (residual: none, 3,000 steps): the default's residual adds X_T, which this ablation replaces by
# the local hands. Stage 1 is the default's: scripts/stage2_ablations.sh trains it with
# --init-from a default run saved at the end of stage 1.
base: ../default.yaml
model:
  hand_projection: false
  blender: {residual: none}
stage2:
  steps: 3000
output_dir: runs/stage2_no_projection
