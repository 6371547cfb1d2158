# The default recipe without the denoisers' skip connection: the recipe of the model the shipped
# one replaced (docs/results.md, "previous model" rows; timing bins, no skip connection). The
# experiments run before it start from this file, so that each still trains what its notes
# measured (docs/notes/experiments.md).
base: ../default.yaml
model:
  body_denoiser: {skip_connection: false}
  text_denoiser: {skip_connection: false}
output_dir: runs/default_without_skip
