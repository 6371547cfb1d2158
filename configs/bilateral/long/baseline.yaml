# The baseline (../baseline.yaml) with 3x the stage-one steps, as long/full.yaml.
base: ../baseline.yaml
stage_one: {steps: 1800}
checkpoint_every: 600
output_dir: runs/bilateral_long/baseline
