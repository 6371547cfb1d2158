"""Velocity and acceleration terms of the training losses, against hand-computed values."""

import pytest
import torch

from both2hands.training.config import BlendLossConfig, Stage1Config
from both2hands.training.objectives import masked_difference_l1, temporal_l1


def _ramp(values: list[float]) -> torch.Tensor:
    """A batch of one ``(1, frames, 1, 1)`` sequence."""
    return torch.tensor(values)[None, :, None, None]


def test_differences_of_a_line_and_a_parabola():
    frames = torch.arange(6.0)
    none = torch.zeros(1, 6, dtype=torch.bool)
    line, parabola = _ramp((2 * frames).tolist()), _ramp((frames**2).tolist())
    zero = torch.zeros_like(line)
    assert masked_difference_l1(line, zero, none, 1).item() == pytest.approx(2.0)
    assert masked_difference_l1(line, zero, none, 2).item() == pytest.approx(0.0)
    assert masked_difference_l1(parabola, zero, none, 2).item() == pytest.approx(2.0)
    # Matching the target's motion costs nothing even when offset from it.
    assert masked_difference_l1(line + 5.0, line, none, 1).item() == pytest.approx(0.0)


def test_differences_that_touch_padding_do_not_count():
    prediction = _ramp([0.0, 1.0, 2.0, 100.0])  # the last frame is padding
    padding = torch.tensor([[False, False, False, True]])
    zero = torch.zeros_like(prediction)
    assert masked_difference_l1(prediction, zero, padding, 1).item() == pytest.approx(1.0)
    assert masked_difference_l1(prediction, zero, padding, 2).item() == pytest.approx(0.0)


def test_weights_and_validation():
    zigzag = _ramp([0.0, 1.0, 0.0, 1.0, 0.0])
    smooth = torch.zeros_like(zigzag)
    none = torch.zeros(1, 5, dtype=torch.bool)
    # |first differences| = 1 everywhere; |second differences| = 2 everywhere.
    assert temporal_l1(zigzag, smooth, none, 0.5, 0.25).item() == pytest.approx(0.5 + 0.5)
    assert temporal_l1(zigzag, smooth, none, 0.0, 0.0) is None
    with pytest.raises(ValueError, match="stage1.velocity_loss and acceleration_loss"):
        Stage1Config(velocity_loss=-1.0)
    with pytest.raises(ValueError, match="use them with blend_loss.mode: ground_truth"):
        BlendLossConfig(mode="paper", velocity_loss=1.0)


def test_sample_weights_scale_each_sequence():
    # Two sequences: a zigzag (|first differences| = 1) and a still one matching its target.
    batch = torch.cat([_ramp([0.0, 1.0, 0.0, 1.0, 0.0]), _ramp([3.0] * 5)])
    target = torch.zeros_like(batch)
    none = torch.zeros(2, 5, dtype=torch.bool)
    # 4 differences per sequence, 8 in all; only the zigzag's 4 cost 1 each.
    assert masked_difference_l1(batch, target, none, 1).item() == pytest.approx(0.5)
    weighted = masked_difference_l1(batch, target, none, 1, torch.tensor([0.25, 1.0]))
    assert weighted.item() == pytest.approx(0.25 * 0.5)


def test_signal_power_weights_by_the_noise_level():
    from both2hands.diffusion import MotionDiffusion
    from both2hands.models import HandDenoiser
    from both2hands.models.denoiser import DenoiserConfig
    from both2hands.training.objectives import Stage1Objective

    diffusion = MotionDiffusion()
    tiny = DenoiserConfig(latent_dim=8, num_layers=1, num_heads=2, ff_dim=8)
    denoiser = HandDenoiser(tiny)
    objective = Stage1Objective(
        denoiser, denoiser, diffusion, velocity_loss=1.0, temporal_signal_power=2.0
    )
    timesteps = torch.tensor([0, 500, 999])
    alpha_bar = diffusion.alphas_cumprod()[timesteps]
    weight = objective._temporal_weight(timesteps)
    assert torch.allclose(weight, alpha_bar**2)
    # The noisiest step hardly counts; the cleanest counts almost fully.
    assert weight[2] < 1e-4 < 0.99 < weight[0]
    uniform = Stage1Objective(denoiser, denoiser, diffusion, velocity_loss=1.0)
    assert uniform._temporal_weight(timesteps) is None
    with pytest.raises(ValueError, match="stage1.temporal_signal_power"):
        Stage1Config(temporal_signal_power=-1.0)


def test_l2_norm_squares_each_difference_error() -> None:
    # Hand-computed: first differences of a zigzag 0, 2, 0, 2 are +2, -2, +2 against a still
    # target: L1 mean 2, squared mean 4; second differences -4, +4: L1 4, squared 16.
    zigzag = torch.tensor([0.0, 2.0, 0.0, 2.0]).reshape(1, 4, 1, 1)
    still = torch.zeros_like(zigzag)
    none = torch.zeros(1, 4, dtype=torch.bool)
    assert masked_difference_l1(zigzag, still, none, 1, norm="l2").item() == pytest.approx(4.0)
    assert masked_difference_l1(zigzag, still, none, 2, norm="l2").item() == pytest.approx(16.0)
    assert temporal_l1(zigzag, still, none, 1.0, 0.5, norm="l2").item() == pytest.approx(4 + 8)
    # A slow ramp costs little and a step much under l2; l1 charges both the same total change.
    ramp = torch.linspace(0.0, 1.0, 11).reshape(1, 11, 1, 1)
    step = (torch.arange(11) >= 5).float().reshape(1, 11, 1, 1)
    flat = torch.zeros_like(ramp)
    pad = torch.zeros(1, 11, dtype=torch.bool)
    l1 = [masked_difference_l1(x, flat, pad, 1).item() for x in (ramp, step)]
    l2 = [masked_difference_l1(x, flat, pad, 1, norm="l2").item() for x in (ramp, step)]
    assert l1[0] == pytest.approx(l1[1])
    assert l2[1] == pytest.approx(10 * l2[0])
    with pytest.raises(ValueError, match="norm"):
        temporal_l1(zigzag, still, none, 1.0, 0.0, norm="l3")
