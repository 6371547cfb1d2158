# Gesture-balance experiment (docs/results.md, quality gate): the 600-step baseline with windows
# drawn by gesture rarity, as the default draws them.
base: baseline_600.yaml
data:
  balance_gestures: 1.0
output_dir: runs/exp/balance_1.0_600
