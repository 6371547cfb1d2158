# The recipe before it (default_span_blend_temporal2.yaml) with stage one trained twice as long,
# 3,500 steps instead of 1,750 (docs/notes/experiments.md, "Stage one trained twice as long"). It
# shipped, so it is now the default recipe itself (../default.yaml, whose stage one is 3,500
# steps); this file is kept so that the notes' commands still run.
base: ../default.yaml
output_dir: runs/default_stage1_3500
