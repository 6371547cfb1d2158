# Stage-2 ablation of the default recipe: the blender trains on the frozen denoisers' single-step
# predictions from noised ground truth (the official code) instead of their samples; guidance
# back to 1, which only sampled inputs use. Stage 1 is the default's: scripts/stage2_ablations.sh
# trains it with --init-from a default run saved at the end of stage 1.
base: ../default.yaml
stage2:
  inputs: single_step
  guidance: 1.0
output_dir: runs/stage2_single_step
