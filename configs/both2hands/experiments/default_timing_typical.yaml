# The timing candidate (default_timing.yaml) as chosen on val: the exported model takes each
# hand's most likely timing (timing_temperature: 0), while stage two still trains the blender on
# drawn timings (stage2.timing_temperature: 1), as the model read on val was trained
# (docs/notes/experiments.md, "Each hand told when it moves").
base: default_timing.yaml
model:
  text_denoiser: {timing_temperature: 0.0}
stage2:
  timing_temperature: 1.0
output_dir: runs/default_timing_typical
