# The shipped model's recipe (../default.yaml) with 3x the stage-one steps (1,800 steps of 32
# windows = 3.5 epochs of the synthetic train split): does the ranking of the 600-step runs hold
# with more training?
base: ../default.yaml
stage_one: {steps: 1800}
checkpoint_every: 600
output_dir: runs/bilateral_long/full
