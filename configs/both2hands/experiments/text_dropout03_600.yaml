# A 600-step stage-1 pilot of the default recipe whose text denoiser drops its text for 30 % of
# the windows instead of 10 % (model.text_denoiser.condition_dropout: 0.3): the unconditional
# model, which shares the weights, must read the motion from its noised input alone. Read
# against pilot_600.yaml (docs/notes/experiments.md).
base: pilot_600.yaml
model:
  text_denoiser: {condition_dropout: 0.3}
output_dir: runs/exp/text_dropout03_600
