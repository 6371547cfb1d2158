# Ablation row (+ L_dis + L_perc + SRM).
base: full.yaml
model:
  stage_one: {tmm: false}
output_dir: runs/bilateral_ablation/branches_dis_perc_srm
