# Text-branch experiment (docs/results.md): the 600-step baseline with two trainable
# self-attention layers over the word tokens (model.text_denoiser.text_layers).
base: baseline_600.yaml
model:
  text_denoiser: {text_layers: 2}
output_dir: runs/exp/text_layers_600
