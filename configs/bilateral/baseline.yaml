# Table 4's baseline (a plain transformer, no hand branches) trained exactly as the shipped
# model (default.yaml): same sizes, data, 400 autoencoder steps (for L_perc, which the baseline
# does not use, kept for an identical schedule) and 600 stage-one steps; no PSS.
base: default.yaml
model:
  stage_one: {variant: baseline, srm: false, tmm: false, dis_loss: false, perc_loss: false}
  pss: {enabled: false}
stage_two: {steps: 0}
output_dir: runs/bilateral_baseline
