# Ablation row (+ L_dis).
base: full.yaml
model:
  stage_one: {srm: false, tmm: false, perc_loss: false}
output_dir: runs/bilateral_ablation/branches_dis
