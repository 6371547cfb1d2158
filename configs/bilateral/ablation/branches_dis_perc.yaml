# Ablation row (+ L_dis + L_perc).
base: full.yaml
model:
  stage_one: {srm: false, tmm: false}
output_dir: runs/bilateral_ablation/branches_dis_perc
