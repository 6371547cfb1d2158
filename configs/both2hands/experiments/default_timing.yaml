# The previous default recipe (default_without_skip.yaml) with each hand's timing drawn from the
# timing head at inference (timing_temperature: 1) instead of its most likely tenth. Trained and read on val: the gate was
# higher than the model without timing beyond noise, but "shape only" lower by more than two
# standard errors; the most likely tenth (the default) was not (docs/notes/experiments.md, "Each
# hand told when it moves"). Its denoisers and blender are those of the model the shipped one
# replaced (default_without_skip.yaml): only the export differs.
base: default_without_skip.yaml
model:
  text_denoiser: {timing_temperature: 1.0}
output_dir: runs/default_timing
