# Text-branch experiments baseline (docs/results.md, quality gate): the default text denoiser,
# stage 1 only, 600 steps, with a tiny body denoiser so that the text branch takes the time, and
# uniform windows; measured with the text branch alone (check_gestures.py --body-branch none).
# The other 600-step experiments start from this file.
base: default_without_timing.yaml
model:
  body_denoiser: {latent_dim: 32, num_layers: 1, ff_dim: 64}
data:
  balance_gestures: 0.0
stage1:
  steps: 600
stage2:
  steps: 0
checkpoint_every: 300
output_dir: runs/exp/baseline_600
