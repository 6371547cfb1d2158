# Ablation row (Table 4 last row: everything), and the base of the other rows, each of which
# switches components off. Short runs for docs/bilateral.md: the shipped model's sizes and data
# (../default.yaml), 400 autoencoder steps, 300 stage-one steps of 32 windows (0.58 epochs of the
# synthetic train split), no PSS.
base: ../default.yaml
model:
  pss: {enabled: false}
stage_one: {steps: 300}
stage_two: {steps: 0}
checkpoint_every: 700
output_dir: runs/bilateral_ablation/full
