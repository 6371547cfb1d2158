"""The hand-written samplers against the ``diffusers`` schedulers they reproduce."""

import pytest
import torch
from diffusers import DDIMScheduler, DDPMScheduler, DPMSolverMultistepScheduler

from both2hands.diffusion import BETA_SCHEDULES, DiffusionConfig, MotionDiffusion


def _reference(name: str, config: DiffusionConfig, steps: int):
    kwargs = config.scheduler_kwargs()
    if name == "ddpm":
        scheduler = DDPMScheduler(**kwargs, clip_sample=False, timestep_spacing="trailing")
    elif name == "ddim":
        scheduler = DDIMScheduler(
            **kwargs, clip_sample=False, set_alpha_to_one=True, timestep_spacing="trailing"
        )
    else:
        scheduler = DPMSolverMultistepScheduler(
            **kwargs, algorithm_type="dpmsolver++", solver_order=2, timestep_spacing="trailing"
        )
    scheduler.set_timesteps(steps)
    return scheduler


def _fake_prediction(sample: torch.Tensor, timestep: int) -> torch.Tensor:
    # A prediction that depends on the sample and the step, so that history matters (DPM 2M).
    return torch.tanh(0.7 * sample + 0.001 * timestep)


@pytest.mark.parametrize("schedule", BETA_SCHEDULES)
@pytest.mark.parametrize(
    ("name", "steps"),
    [
        ("ddpm", 7),
        ("ddpm", 1000),
        ("ddim", 13),
        ("ddim", 50),
        ("dpm", 1),
        ("dpm", 2),
        ("dpm", 20),
        ("dpm", 33),
    ],
)
@pytest.mark.parametrize("shift", [1.0, 3.0])
def test_sampler_matches_diffusers_step_for_step(schedule, name, steps, shift):
    # A shifted schedule reaches diffusers as its trained_betas.
    config = DiffusionConfig(beta_schedule=schedule, snr_shift=shift)
    ours = MotionDiffusion(config).sampler(name, steps)
    reference = _reference(name, config, steps)
    assert torch.equal(ours.timesteps, reference.timesteps)
    assert ours.init_noise_sigma == reference.init_noise_sigma
    start = torch.randn(2, 6, 30, 9, generator=torch.Generator().manual_seed(0))
    sample_ours, sample_reference = start.clone(), start.clone()
    generator_ours = torch.Generator().manual_seed(5)
    generator_reference = torch.Generator().manual_seed(5)
    for timestep in ours.timesteps:
        clean = _fake_prediction(sample_ours, int(timestep))
        sample_ours = ours.step(clean, timestep, sample_ours, generator=generator_ours)
        clean = _fake_prediction(sample_reference, int(timestep))
        sample_reference = reference.step(
            clean, timestep, sample_reference, generator=generator_reference, return_dict=False
        )[0]
        torch.testing.assert_close(sample_ours, sample_reference, atol=2e-6, rtol=1e-5)


@pytest.mark.parametrize("schedule", BETA_SCHEDULES)
def test_forward_process_matches_diffusers(schedule):
    config = DiffusionConfig(beta_schedule=schedule)
    ours = MotionDiffusion(config)
    reference = DDPMScheduler(**config.scheduler_kwargs(), clip_sample=False)
    assert torch.equal(ours.alphas_cumprod(), reference.alphas_cumprod)
    clean = torch.randn(4, 5, 30, 9)
    noise = torch.randn(4, 5, 30, 9)
    timesteps = torch.tensor([0, 17, 500, 999])
    torch.testing.assert_close(
        ours.add_noise(clean, noise, timesteps),
        reference.add_noise(clean, noise, timesteps),
        atol=0,
        rtol=0,
    )


def test_generation_path_does_not_import_diffusers_or_dynamo():
    import subprocess
    import sys

    code = (
        "import sys, torch; from both2hands.diffusion import MotionDiffusion; "
        "s = MotionDiffusion().sampler('dpm'); x = torch.zeros(1, 3)\n"
        "for t in s.timesteps: x = s.step(torch.ones(1, 3), t, x)\n"
        "print(sorted(m for m in ('diffusers', 'torch._dynamo') if m in sys.modules), x.sum().item())"
    )
    output = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.split()
    assert output == ["[]", "3.0"]
