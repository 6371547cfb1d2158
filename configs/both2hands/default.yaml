# The CPU default shipped inside the package: the paper's architecture at a size that trains on
# a 2-core CPU (scripts/train_default.sh), with the offline MiniLM text encoder (384-d). Beyond
# the paper, the text denoiser also attends to MiniLM's word tokens (text_tokens), training
# windows are drawn by gesture rarity (balance_gestures), each hand is its own token per two
# frames in the text denoiser (hand_tokens, frames_per_token), each hand reads the words through
# its own decoder (hand_text_layers) with a summary head trained by an auxiliary loss
# (summary_head, stage1.summary_loss), both denoisers train without dropout, the blender corrects
# the text-branch hands instead of decoding them anew (blender.residual) and trains on guided
# sampled branch outputs (stage2.inputs, stage2.guidance). For smooth hands: the text denoiser's
# output passes a learned temporal layer (output_smoothing), both stages add velocity and
# acceleration terms to their losses, and every window is seen in its canonical frame (frame).
# Windows are 300 frames, the longest clip of the benchmark, so that a training window holds
# the whole clip its text describes (window; a 150-frame window cut from a longer clip showed
# half of what the text said, and the text denoiser learned to hold a pose).
# The exported model carries joint limits (model.joint_limits): the training data's largest angle
# of each hand joint plus a margin, applied to every generated hand.
# Each hand is told when it moves (timing_bins): the text denoiser reads the tenth of the window
# that holds the centroid of the hand's motion energy, and a timing head learns that tenth given
# the text (stage1.timing_loss). The exported model takes each hand's most likely tenth
# (timing_temperature: 0); stage two trains the blender on drawn tenths (stage2.timing_temperature).
# Both denoisers add a skip connection to their x0 prediction (skip_connection): a linear decoding
# of the noisy tokens' own input embedding, so that at low noise the detail of the input can pass
# through what the network's width cannot carry through its layers. The path is gated as Wiener's
# filter would pass a detail of deviation s (skip_detail_scale: s learned per hand joint and
# feature, from 0.3), shut where the noise outgrows it. The model samples without guidance
# (guidance: 1); the blender trains on branch outputs sampled at guidance 2.5 (stage2.guidance).
# Each hand's text reader gives a code per quarter of the window (hand_code_spans), blended
# between the quarters' centres (hand_code_blend) and added to that hand's tokens, and the summary
# head predicts each quarter's mean from its code (summary_segments), so that the first shape of
# a transition reaches the first frames from the words; stage one's velocity and acceleration
# terms are doubled so that such a transition is made at the data's speed. Stage one trains
# 3,500 steps, twice the recipe before it (experiments/default_span_blend_temporal2.yaml).
# What each choice measured:
# docs/results.md; how it departs from the paper: docs/paper-vs-code.md. Variants start from
# this file (base:).
model:
  body_denoiser: {body_joints: 22, skip_connection: true, skip_detail_scale: 0.3, latent_dim: 128, num_layers: 3, num_heads: 4, ff_dim: 256, dropout: 0.0}
  text_denoiser: {text_dim: 384, text_tokens: 64, hand_tokens: true, frames_per_token: 2, hand_text_layers: 2, summary_head: true, hand_code_spans: 4, summary_segments: 4, hand_code_blend: true, output_smoothing: 3, timing_bins: 10, timing_temperature: 0.0, skip_connection: true, skip_detail_scale: 0.3, latent_dim: 128, num_layers: 3, num_heads: 4, ff_dim: 256, dropout: 0.0}
  blender: {latent_dim: 128, num_layers: 4, num_heads: 4, ff_dim: 256, dropout: 0.1, residual: text}
  diffusion: {num_train_timesteps: 1000, beta_schedule: squaredcos_cap_v2}
  text_encoder: {name: minilm}
  window: 300                   # 10 s at 30 fps: every benchmark clip in one window
  fps: 30.0
  frame: canonical              # each window Y-up, its first pelvis at the origin, facing +z
  guidance: 1.0                 # classifier-free guidance when a call gives none (1: none; docs/results.md)
data:
  source: data/synthetic        # bash scripts/train_default.sh writes it first
  train_split: train
  stride: 30
  min_frames: 30
  balance_gestures: 1.0         # every hand shape about equally often (docs/training.md)
optim:
  lr: 5.0e-4                    # the paper's 1e-4 is for 2,000 epochs; a CPU hour needs a larger step
  weight_decay: 2.0e-4
  batch_size: 16                # windows of 300 frames: as many frames a step as 32 of 150
  grad_clip: 1.0
  ema_decay: 0.995
  warmup_steps: 200
stage1:
  steps: 3500
  summary_loss: 1.0             # weight of the summary head's loss (model.text_denoiser.summary_head)
  velocity_loss: 2.0            # x0 frame-to-frame differences against the data's (MDM's geometric losses)
  acceleration_loss: 2.0        # the same on second differences
  timing_loss: 1.0              # the timing head's cross-entropy (model.text_denoiser.timing_bins)
stage2:
  steps: 600
  inputs: sampled               # the blender trains on the frozen branches' DPM-Solver++ samples
  windows: 1024
  sampler: dpm
  guidance: 2.5                 # stage two's samples: guided, as the models before this one sampled
  timing_temperature: 1.0       # stage two's samples draw each hand's timing from the head
blend_loss:
  mode: ground_truth            # see docs/results.md for the comparison with the paper's loss
  w_body: 0.8
  w_text: 0.2
  velocity_loss: 1.0
  acceleration_loss: 1.0
seed: 0
mixed_precision: "no"
log_every: 25
checkpoint_every: 250
output_dir: runs/default
