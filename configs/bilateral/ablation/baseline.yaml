# Ablation row (Table 4 'Baseline': plain transformer, no hand branches).
base: full.yaml
model:
  stage_one: {variant: baseline, srm: false, tmm: false, dis_loss: false, perc_loss: false}
output_dir: runs/bilateral_ablation/baseline
