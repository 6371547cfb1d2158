# The span-code recipe (experiments/default_span_codes.yaml) with each token's span code blended
# between the centres of the quarters around it (hand_code_blend), so that the code a hand's
# frames are told changes gradually instead of at once at a quarter's boundary
# (docs/notes/experiments.md, "Span codes: the first shape sent to the first frames").
base: default_span_codes.yaml
model:
  text_denoiser: {hand_code_blend: true}
output_dir: runs/default_span_blend
