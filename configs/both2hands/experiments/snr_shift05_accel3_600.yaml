# snr_shift05_600.yaml (the schedule's signal-to-noise ratio multiplied by 4), with stage 1's
# acceleration term weighted 3 instead of 1 against the jitter that shift added; read against
# pilot_600.yaml (docs/notes/experiments.md).
base: snr_shift05_600.yaml
stage1:
  acceleration_loss: 3.0
output_dir: runs/exp/snr_shift05_accel3_600
