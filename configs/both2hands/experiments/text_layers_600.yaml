# Text-branch experiment: the baseline (baseline_600.yaml) with two trainable self-attention layers
# over the word tokens (text_denoiser.text_layers: 2). Stage 1 only, 600 steps, tiny body denoiser;
# measured with the text branch alone (check_gestures.py --body-branch none).
model:
  body_denoiser: {body_joints: 22, latent_dim: 32, num_layers: 1, num_heads: 4, ff_dim: 64, dropout: 0.1}
  text_denoiser: {text_dim: 384, text_tokens: 64, text_layers: 2, latent_dim: 128, num_layers: 3, num_heads: 4, ff_dim: 256, dropout: 0.1}
  blender: {latent_dim: 128, num_layers: 4, num_heads: 4, ff_dim: 256, dropout: 0.1}
  diffusion: {num_train_timesteps: 1000, beta_schedule: squaredcos_cap_v2}
  text_encoder: {name: minilm}
  window: 150
  fps: 30.0
data:
  source: data/synthetic        # bash scripts/train_default.sh writes it first
  train_split: train
  stride: 30
  min_frames: 30
optim:
  lr: 5.0e-4                    # the paper's 1e-4 is for 2,000 epochs; a CPU hour needs a larger step
  weight_decay: 2.0e-4
  batch_size: 32
  grad_clip: 1.0
  ema_decay: 0.995
  warmup_steps: 200
blend_loss:
  mode: ground_truth            # see docs/results.md for the comparison with the paper's loss
  w_body: 0.8
  w_text: 0.2
stage1_steps: 600
stage2_steps: 0
stage2_inputs: sampled          # the blender trains on the frozen branches' DPM-Solver++ samples
stage2_windows: 2048
stage2_sampler: dpm
seed: 0
mixed_precision: "no"
log_every: 25
checkpoint_every: 300
output_dir: runs/exp/text_layers_600
