# The replaced recipe (default_wiener_s03.yaml) with a code per quarter of the window from each
# hand's text reader (hand_code_spans), added to that hand's tokens in the quarter, and the summary
# head predicting each quarter's mean from its code (summary_segments): a transition's first shape
# then reaches the first frames from the words directly (docs/notes/experiments.md, "Transitions
# skip their first shape").
base: default_wiener_s03.yaml
model:
  text_denoiser: {hand_code_spans: 4, summary_segments: 4}
output_dir: runs/default_span_codes
