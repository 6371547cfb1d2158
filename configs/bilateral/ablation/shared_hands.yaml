# Ablation row (Table 4 '†': everything, the two hand transformers share weights).
base: full.yaml
model:
  stage_one: {shared_hand_weights: true}
output_dir: runs/bilateral_ablation/shared_hands
