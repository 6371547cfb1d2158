# The shipped CPU model (bilateral/assets/default_model): the paper's architecture at a smaller
# size, trained on the synthetic train split with one CPU thread. Variants start from this file
# (base:). Train: scripts/train_bilateral.sh (or: bilateral train --config THIS_FILE).
model:
  window: 64
  fps: 30.0
  stage_one:
    variant: full
    dim: 64            # paper: 128
    heads: 4
    body_layers: 1
    hand_layers: 1
    cross_layers: 2    # paper: 3 MHA
    decoder_layers: 2  # paper: 3 MHA
    ff_dim: 128
    dropout: 0.1
    srm: true
    tmm: true
    tmm_before_srm: false
    shared_hand_weights: false
    srm_slots: 32
    tmm_slots: 16
    memory_momentum: 0.8
    memory_temperature: 0.1
    dis_loss: true
    dis_weight: 0.5
    perc_loss: true
    perc_weight: 1.0
    adv_loss: true
    adv_weight: 1.0
    autoencoder_hidden: 128
    discriminator_dim: 32
  pss:
    enabled: true
    prototypes: 256
    noise_dim: 16
    hidden: 128
    prior_steps: 6
    prior_step_size: 0.4
    posterior_steps: 6
    posterior_step_size: 0.1
    sigma_w: 1.0
    sigma_eps: 1.0
    smoothing_sigma: 2.0
    energy_regularization: 1.0
data:
  source: data/synthetic
  train_split: train
  stride: 32
autoencoders: {steps: 400, lr: 1.0e-3, batch_size: 1024}   # frames per batch
stage_one: {steps: 600, lr: 1.0e-3, batch_size: 32}        # 64-frame windows per batch
stage_two: {steps: 400, lr: 1.0e-3, batch_size: 512}       # frames per batch
prototype_frames: 20000
seed: 0
log_every: 20
checkpoint_every: 200
output_dir: runs/bilateral_default
