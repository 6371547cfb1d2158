# The blended span-code recipe (experiments/default_span_blend.yaml) with its stage-1 velocity
# and acceleration terms doubled, so that a transition the span codes bring to the first frames
# is made at the data's speed (docs/notes/experiments.md, "Span codes blended across the
# quarters").
base: default_span_blend.yaml
stage1:
  velocity_loss: 2.0
  acceleration_loss: 2.0
output_dir: runs/default_span_blend_temporal2
