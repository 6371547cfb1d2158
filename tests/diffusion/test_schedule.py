import math

import pytest
import torch

from both2hands.diffusion import SAMPLERS, DiffusionConfig, MotionDiffusion


def test_cosine_schedule_matches_closed_form():
    diffusion = MotionDiffusion()
    alphas = diffusion.alphas_cumprod().double()
    # Nichol & Dhariwal's cosine schedule: ᾱ(t) = f(t)/f(0), f(t) = cos²(((t/T) + s)/(1 + s) · π/2),
    # discretised through betas capped at 0.999; early steps follow the closed form closely.
    s, steps = 0.008, 1000

    def f(t):
        return math.cos((t / steps + s) / (1 + s) * math.pi / 2) ** 2

    for t in (0, 100, 500, 900):
        assert alphas[t].item() == pytest.approx(f(t + 1) / f(0), rel=1e-3)
    assert torch.all(alphas[1:] < alphas[:-1])


@pytest.mark.parametrize("shift", [0.5, 3.0])
def test_snr_shift_divides_the_signal_to_noise_ratio_by_its_square(shift):
    plain = MotionDiffusion().alphas_cumprod().double()
    shifted = MotionDiffusion(DiffusionConfig(snr_shift=shift)).alphas_cumprod().double()
    ratio = (plain / (1 - plain)) / (shifted / (1 - shifted))
    torch.testing.assert_close(ratio, torch.full_like(ratio, shift**2), rtol=2e-3, atol=0)
    assert torch.all(shifted[1:] < shifted[:-1])
    # A hand-computed step: ᾱ = 0.5 (SNR 1) becomes 1 / (1 + s²).
    middle = int(torch.argmin((plain - 0.5).abs()))
    assert abs(plain[middle].item() - 0.5) < 1e-3
    assert shifted[middle].item() == pytest.approx(1 / (1 + shift**2), abs=2e-3)
    with pytest.raises(ValueError, match="snr_shift"):
        DiffusionConfig(snr_shift=0.0)


def test_add_noise_formula_on_motion_shaped_tensors():
    diffusion = MotionDiffusion()
    clean = torch.randn(3, 10, 30, 9)
    noise = torch.randn(3, 10, 30, 9)
    t = torch.tensor([0, 500, 999])
    noisy = diffusion.add_noise(clean, noise, t)
    alpha = diffusion.alphas_cumprod()[t].view(3, 1, 1, 1)
    torch.testing.assert_close(noisy, alpha.sqrt() * clean + (1 - alpha).sqrt() * noise)


@pytest.mark.parametrize("name", SAMPLERS)
def test_samplers_recover_a_perfectly_predicted_x0(name):
    # With an oracle x0 predictor every sampler must land on x0 at its final step.
    diffusion = MotionDiffusion()
    target = torch.randn(2, 8, 30, 9, generator=torch.Generator().manual_seed(0))
    sampler = diffusion.sampler(name, 25)
    sample = (
        torch.randn(target.shape, generator=torch.Generator().manual_seed(1))
        * sampler.init_noise_sigma
    )
    for t in sampler.timesteps:
        sample = sampler.step(target, t, sample, generator=torch.Generator().manual_seed(int(t)))
    torch.testing.assert_close(sample, target, atol=1e-5, rtol=0)
    assert sampler.timesteps[0] == 999 and len(sampler.timesteps) == 25


def test_default_steps_and_errors():
    diffusion = MotionDiffusion(DiffusionConfig())
    assert [len(diffusion.sampler(name).timesteps) for name in SAMPLERS] == [1000, 50, 20]
    with pytest.raises(ValueError, match="Unknown sampler"):
        diffusion.sampler("euler")
    with pytest.raises(ValueError, match="steps"):
        diffusion.sampler("ddim", 0)


def test_timestep_sampling_is_uniform_over_range():
    t = MotionDiffusion().sample_timesteps(20000, generator=torch.Generator().manual_seed(0))
    assert t.min() == 0 and t.max() == 999
    assert abs(t.double().mean().item() - 499.5) < 10
