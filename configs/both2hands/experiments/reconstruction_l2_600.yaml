# A 600-step stage-1 pilot of the default recipe with both denoisers' x0 error squared
# (stage1.reconstruction_norm: l2, MDM's loss; the paper's is L1), read against pilot_600.yaml
# (docs/notes/experiments.md).
base: pilot_600.yaml
stage1:
  reconstruction_norm: l2
output_dir: runs/exp/reconstruction_l2_600
