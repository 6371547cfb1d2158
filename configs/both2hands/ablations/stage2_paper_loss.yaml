# Stage-2 ablation of the default recipe: the official blend loss (0.8 to X_B, 0.2 to X_T)
# instead of the ground-truth one. Stage 1 is the default's: scripts/stage2_ablations.sh trains
# it with --init-from a default run saved at the end of stage 1.
base: ../default.yaml
blend_loss:
  mode: paper
  velocity_loss: 0.0            # the temporal terms compare with the ground truth, which the
  acceleration_loss: 0.0        # paper's loss does not read
output_dir: runs/stage2_paper_loss
