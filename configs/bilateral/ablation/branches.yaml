# Ablation row (Table 4 'Full Model' alone: bilateral branches, no L_dis, L_perc, SRM, TMM).
base: full.yaml
model:
  stage_one: {srm: false, tmm: false, dis_loss: false, perc_loss: false}
output_dir: runs/bilateral_ablation/branches
