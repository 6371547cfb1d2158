# Ablation row (Table 4 '#': everything, TMM before SRM).
base: full.yaml
model:
  stage_one: {tmm_before_srm: true}
output_dir: runs/bilateral_ablation/tmm_before_srm
