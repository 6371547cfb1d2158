# The default recipe with each hand told when it moves (model.text_denoiser.timing_bins): the
# text denoiser is given the tenth of the window that holds the centroid of the hand's motion
# energy, and its timing head learns that tenth's distribution given the text (stage1.timing_loss);
# sampling draws it from the head. A text fixes what a hand does, not when, and the default's text
# branch made one motion per text, the average over timings (docs/notes/experiments.md).
base: ../default.yaml
model:
  text_denoiser: {timing_bins: 10}
stage1:
  timing_loss: 1.0
output_dir: runs/default_timing
