"""The denoisers' skip connection: x0 = sqrt(ᾱ_t) x_t + sqrt(1 - ᾱ_t) F, the schedule from the
model config, refused where it cannot work."""

import pytest
import torch

from both2hands.checkpoint import load_model_folder
from both2hands.diffusion import DiffusionConfig
from both2hands.models import DenoiserConfig, HandDenoiser

TINY = dict(latent_dim=16, num_layers=1, num_heads=2, ff_dim=16, dropout=0.0)


def _pair(**config):
    """A denoiser with the skip connection and one without, with the same weights."""
    alphas_cumprod = DiffusionConfig().alphas_cumprod()
    torch.manual_seed(0)
    skip = HandDenoiser(DenoiserConfig(skip_connection=True, **config, **TINY), alphas_cumprod)
    plain = HandDenoiser(DenoiserConfig(**config, **TINY))
    plain.load_state_dict(skip.state_dict())  # the schedule is not part of the weights
    return skip.eval(), plain.eval(), alphas_cumprod


def test_skip_prediction_is_the_signal_share_of_the_input_plus_the_noise_share_of_the_network():
    skip, plain, alphas_cumprod = _pair(text_dim=8, hand_tokens=True, frames_per_token=2)
    hands, text = torch.randn(3, 10, 30, 9), torch.randn(3, 8)
    steps = torch.tensor([0, 500, 999])
    network = plain(hands, steps, text=text)
    a = alphas_cumprod[steps][:, None, None, None]
    expected = a.sqrt() * hands + (1 - a).sqrt() * network
    torch.testing.assert_close(skip(hands, steps, text=text), expected)
    # Hand-computed ends: at t = 0 (ᾱ = 0.99996 on the cosine schedule) the input passes almost
    # unchanged; at t = 999 (ᾱ ≈ 0) the prediction is the network's alone.
    out = skip(hands, steps, text=text)
    assert (out[0] - hands[0]).abs().max() < 0.01 * (1 + network[0].abs().max())
    torch.testing.assert_close(out[2], network[2], atol=1e-3, rtol=0)


def test_a_single_timestep_serves_the_whole_batch():
    skip, _, _ = _pair(body_joints=22)
    hands, body = torch.randn(2, 6, 30, 9), torch.randn(2, 6, 22, 9)
    together = skip(hands, torch.tensor([100]), body=body)
    one = skip(hands[1:], torch.tensor([100]), body=body[1:])
    torch.testing.assert_close(together[1:], one)


def test_refusals_name_what_to_change():
    with pytest.raises(ValueError, match="set output_smoothing to 0"):
        DenoiserConfig(skip_connection=True, output_smoothing=3)
    with pytest.raises(ValueError, match="pass alphas_cumprod"):
        HandDenoiser(DenoiserConfig(skip_connection=True, **TINY))


def test_a_saved_model_with_skip_connections_loads_with_its_schedule(tmp_path, tiny_model_writer):
    folder = tiny_model_writer(tmp_path / "model", text_denoiser={"skip_connection": True})
    model = load_model_folder(folder)
    text_denoiser = model.networks["text_denoiser"]
    assert model.config.text_denoiser.skip_connection
    torch.testing.assert_close(
        text_denoiser.alphas_cumprod, model.config.diffusion.alphas_cumprod()
    )
    assert "alphas_cumprod" not in text_denoiser.state_dict()
