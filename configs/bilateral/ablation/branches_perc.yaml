# Ablation row (+ L_perc).
base: full.yaml
model:
  stage_one: {srm: false, tmm: false, dis_loss: false}
output_dir: runs/bilateral_ablation/branches_perc
