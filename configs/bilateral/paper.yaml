# The paper's recipe (Qi et al. 2023, §4.1 and supplement §1): C = 128, 3 MHA in each hand
# branch and in the decoder, Adam lr 0.003, batch 64, 30 epochs. On the synthetic train split
# (16,559 windows of 64 frames, stride 32) an epoch is 259 steps of 64 windows: 30 epochs = 7,770.
# A GPU recipe (time a CPU step with `python scripts/bench_bilateral.py --train-steps 3`).
model:
  window: 64
  fps: 30.0
  stage_one:
    variant: full
    dim: 128
    heads: 4
    body_layers: 3
    hand_layers: 3
    cross_layers: 3
    decoder_layers: 3
    ff_dim: 256
    srm: true
    tmm: true
    dis_loss: true
    dis_weight: 0.5
    perc_loss: true
    adv_loss: true
  pss:
    enabled: true
    prior_steps: 6
    prior_step_size: 0.4
    posterior_steps: 6
    posterior_step_size: 0.1
    sigma_w: 1.0
    sigma_eps: 1.0
data:
  source: data/synthetic
  stride: 32
autoencoders: {steps: 2000, lr: 1.0e-3, batch_size: 4096}
stage_one: {steps: 7770, lr: 3.0e-3, batch_size: 64}
stage_two: {steps: 3000, lr: 1.0e-3, batch_size: 4096}
output_dir: runs/bilateral_paper
