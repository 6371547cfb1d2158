# The replaced recipe (default_wiener_s03.yaml) with the summary head predicting each hand's mean
# local features over four equal spans of the window, in order, instead of over the whole window
# (summary_segments): on a transition from one shape to another the whole-window mean is mostly the
# second shape, so the hand's code need not tell the first, and the text branch skipped it.
base: default_wiener_s03.yaml
model:
  text_denoiser: {summary_segments: 4}
output_dir: runs/default_summary_segments
