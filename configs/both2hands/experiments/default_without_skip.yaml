# The recipe without the denoisers' skip connection: the recipe of the model before the one the
# shipped model replaced (timing bins, no skip connection; docs/notes/experiments.md). The
# experiments run before it start from this file, so that each still trains what its notes
# measured.
base: default_sqrt_gate.yaml
model:
  body_denoiser: {skip_connection: false}
  text_denoiser: {skip_connection: false}
output_dir: runs/default_without_skip
