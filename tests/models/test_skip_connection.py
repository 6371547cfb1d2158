"""The denoisers' skip connection: ``sqrt(ᾱ_t) S(W x_t + b)`` added to the network's x0, S a
linear decoding of the tokens' input embedding, started at zero, the schedule from the model
config."""

import pytest
import torch

from both2hands.checkpoint import load_model_folder
from both2hands.diffusion import DiffusionConfig
from both2hands.models import DenoiserConfig, HandDenoiser

TINY = dict(latent_dim=16, num_layers=1, num_heads=2, ff_dim=16, dropout=0.0)


def _pair(**config):
    """A denoiser with the skip connection and one without, with the same network weights."""
    alphas_cumprod = DiffusionConfig().alphas_cumprod()
    torch.manual_seed(0)
    skip = HandDenoiser(DenoiserConfig(skip_connection=True, **config, **TINY), alphas_cumprod)
    plain = HandDenoiser(DenoiserConfig(**config, **TINY))
    weights = {k: v for k, v in skip.state_dict().items() if not k.startswith("skip_decoder")}
    plain.load_state_dict(weights)
    return skip.eval(), plain.eval(), alphas_cumprod


def test_the_path_starts_at_zero_so_training_starts_from_the_network_alone():
    skip, plain, _ = _pair(text_dim=8, hand_tokens=True, frames_per_token=2, output_smoothing=3)
    assert skip.skip_decoder.weight.abs().max() == 0
    hands, text, steps = torch.randn(2, 10, 30, 9), torch.randn(2, 8), torch.tensor([0, 700])
    torch.testing.assert_close(skip(hands, steps, text=text), plain(hands, steps, text=text))


def test_the_path_decodes_each_hand_frames_embedding_scaled_by_the_signal_share():
    skip, plain, alphas_cumprod = _pair(text_dim=8, hand_tokens=True)
    with torch.no_grad():
        skip.skip_decoder.weight.normal_()
    hands, text, steps = torch.randn(3, 5, 30, 9), torch.randn(3, 8), torch.tensor([0, 500, 999])
    added = skip(hands, steps, text=text) - plain(hands, steps, text=text)
    embedding, decoder = skip.input_embedding, skip.skip_decoder.weight
    for b, t in enumerate(steps):
        for frame in range(5):
            for hand in (slice(0, 15), slice(15, 30)):  # one token per hand and frame
                token = hands[b, frame, hand].reshape(-1)
                passed = decoder @ (embedding.weight @ token + embedding.bias)
                expected = alphas_cumprod[t].sqrt() * passed.reshape(15, 9)
                torch.testing.assert_close(added[b, frame, hand], expected, atol=2e-5, rtol=1e-4)
    assert added[2].abs().max() < 1e-3 * added[0].abs().max()  # ᾱ ≈ 0 at t = 999


def test_a_single_timestep_serves_the_whole_batch():
    skip, _, _ = _pair(body_joints=22)
    with torch.no_grad():
        skip.skip_decoder.weight.normal_()
    hands, body = torch.randn(2, 6, 30, 9), torch.randn(2, 6, 22, 9)
    together = skip(hands, torch.tensor([100]), body=body)
    one = skip(hands[1:], torch.tensor([100]), body=body[1:])
    torch.testing.assert_close(together[1:], one)


def test_a_denoiser_with_the_path_refuses_to_be_built_without_the_schedule():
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
    state = text_denoiser.state_dict()
    assert "alphas_cumprod" not in state and "skip_decoder.weight" in state


def test_the_wiener_gate_at_unit_scale_is_the_signal_share_and_closes_with_the_noise():
    alphas_cumprod = DiffusionConfig().alphas_cumprod()
    config = dict(text_dim=8, hand_tokens=True, skip_connection=True, **TINY)
    torch.manual_seed(0)
    signal = HandDenoiser(DenoiserConfig(**config), alphas_cumprod).eval()
    wiener = HandDenoiser(DenoiserConfig(skip_detail_scale=1.0, **config), alphas_cumprod).eval()
    wiener.load_state_dict(signal.state_dict(), strict=False)
    with torch.no_grad():
        signal.skip_decoder.weight.normal_()
        wiener.skip_decoder.weight.copy_(signal.skip_decoder.weight)
    hands, text, steps = torch.randn(3, 4, 30, 9), torch.randn(3, 8), torch.tensor([0, 300, 900])
    torch.testing.assert_close(wiener(hands, steps, text=text), signal(hands, steps, text=text))

    # s = 0.1 for one joint's features: the gate is s² sqrt(ᾱ) / (s² ᾱ + 1 - ᾱ), by hand.
    with torch.no_grad():
        wiener.skip_log_scale[4] = torch.log(torch.tensor(0.1))
    plain_added = signal(hands, steps, text=text) - _without_path(signal, hands, steps, text)
    added = wiener(hands, steps, text=text) - _without_path(signal, hands, steps, text)
    for b, t in enumerate(steps.tolist()):
        alpha_bar = float(alphas_cumprod[t])
        gate = 0.01 * alpha_bar**0.5 / (0.01 * alpha_bar + 1 - alpha_bar)
        expected = plain_added[b, :, 4] / alpha_bar**0.5 * gate
        torch.testing.assert_close(added[b, :, 4], expected, atol=1e-5, rtol=1e-4)
        torch.testing.assert_close(added[b, :, 5], plain_added[b, :, 5])
    # At t = 300 (noise of deviation 0.6 against the detail's 0.1) the path is nearly shut.
    assert added[1, :, 4].abs().max() < 0.05 * plain_added[1, :, 4].abs().max()


def _without_path(denoiser, hands, steps, text):
    """The denoiser's output with its skip decoding at zero."""
    saved = denoiser.skip_decoder.weight.detach().clone()
    with torch.no_grad():
        denoiser.skip_decoder.weight.zero_()
        output = denoiser(hands, steps, text=text)
        denoiser.skip_decoder.weight.copy_(saved)
    return output


def test_the_detail_scale_is_learned_per_joint_and_feature_and_checked():
    alphas_cumprod = DiffusionConfig().alphas_cumprod()
    denoiser = HandDenoiser(
        DenoiserConfig(skip_connection=True, skip_detail_scale=0.2, body_joints=22, **TINY),
        alphas_cumprod,
    )
    assert denoiser.skip_log_scale.shape == (30, 9)
    torch.testing.assert_close(denoiser.skip_log_scale.exp(), torch.full((30, 9), 0.2))
    assert denoiser.skip_log_scale.requires_grad
    with pytest.raises(ValueError, match="needs skip_connection"):
        DenoiserConfig(skip_detail_scale=0.2, **TINY)
    with pytest.raises(ValueError, match="must be positive"):
        DenoiserConfig(skip_connection=True, skip_detail_scale=0.0, **TINY)


def test_a_smoothed_path_passes_the_temporal_layer_with_the_network_output():
    alphas_cumprod = DiffusionConfig().alphas_cumprod()
    config = dict(text_dim=8, hand_tokens=True, output_smoothing=3, skip_connection=True, **TINY)
    torch.manual_seed(0)
    after = HandDenoiser(DenoiserConfig(**config), alphas_cumprod).eval()
    before = HandDenoiser(DenoiserConfig(skip_smoothed=True, **config), alphas_cumprod).eval()
    with torch.no_grad():
        after.skip_decoder.weight.normal_()
    before.load_state_dict(after.state_dict())
    hands, text, steps = torch.randn(2, 9, 30, 9), torch.randn(2, 8), torch.tensor([0, 400])
    plain = _without_path(after, hands, steps, text)
    path = after(hands, steps, text=text) - plain  # the path added after the layer: unsmoothed
    smoothed = before(hands, steps, text=text) - plain
    torch.testing.assert_close(smoothed, before._smooth(path, None), atol=2e-5, rtol=1e-4)
    # The layer (started as the binomial smoother) changes what the path adds.
    assert not torch.allclose(smoothed, path, atol=1e-3)
    with pytest.raises(ValueError, match="skip_smoothed adds the skip connection before"):
        DenoiserConfig(skip_connection=True, skip_smoothed=True, **TINY)
