# The default recipe without the span codes and with stage one's velocity and acceleration terms
# at 1: the recipe of the model the shipped one replaced (docs/results.md, "previous model" rows).
# The experiments run before it start from this file, so that each still trains what its notes
# measured (docs/notes/experiments.md).
base: ../default.yaml
model:
  text_denoiser: {hand_code_spans: 1, summary_segments: 1, hand_code_blend: false}
stage1:
  velocity_loss: 1.0
  acceleration_loss: 1.0
output_dir: runs/default_wiener_s03
