"""PSS: Langevin updates against hand-computed ones, the posterior chain, trained sampling."""

import math
from dataclasses import replace

import torch
from bilateral_helpers import TINY_PSS
from torch import nn

from bilateral.pss import PrototypicalSampler, langevin_chain, temporal_smooth


def test_langevin_steps_match_hand_computed_quadratic_updates():
    curvature = torch.tensor([1.0, 2.0, 4.0])

    def energy(w):
        return 0.5 * (curvature * w * w).sum(-1)  # gradient: curvature * w

    start = torch.tensor([[1.0, -1.0, 0.5]])
    result = langevin_chain(
        energy, start, steps=2, step_size=0.4, generator=torch.Generator().manual_seed(3)
    )
    noise = torch.Generator().manual_seed(3)
    expected = start
    for _ in range(2):
        e = torch.randn(expected.shape, generator=noise)
        expected = expected - 0.4 * curvature * expected + math.sqrt(0.8) * e
    torch.testing.assert_close(result, expected)


def test_prior_chain_is_equation_eight_with_a_flat_header():
    sampler = PrototypicalSampler(TINY_PSS, feature_dim=3)
    nn.init.zeros_(sampler.header.layers[-1].weight)  # S_α constant: ∇M = w / σ_w²
    result = sampler.prior_sample((5,), generator=torch.Generator().manual_seed(1))
    noise = torch.Generator().manual_seed(1)
    w = torch.randn(5, TINY_PSS.noise_dim, generator=noise)  # w_0 ~ N(0, σ_w² I), σ_w = 1
    for _ in range(6):
        w = w - 0.4 * w + math.sqrt(0.8) * torch.randn(w.shape, generator=noise)
    torch.testing.assert_close(result, w)


def test_posterior_chain_moves_w_towards_explaining_the_observation():
    torch.manual_seed(0)
    sampler = PrototypicalSampler(TINY_PSS, feature_dim=3)
    linear = nn.Linear(3 + TINY_PSS.noise_dim, 90)
    sampler.generator = linear
    chains = 2000
    prototype = torch.zeros(chains, 3)
    target = torch.tensor([2.0, -1.0, 0.5, 1.5])
    observed = sampler.generate(prototype, target.expand(chains, 4)).detach()
    generator = torch.Generator().manual_seed(0)
    start = sampler.initial((chains,), torch.Generator().manual_seed(0))
    posterior = sampler.posterior_sample(prototype, observed, generator)
    with torch.no_grad():
        before = (observed - sampler.generate(prototype, start)).norm(dim=-1).mean()
        after = (observed - sampler.generate(prototype, posterior)).norm(dim=-1).mean()
    assert after < 0.7 * before
    assert (posterior.mean(0) - target).norm() < (start.mean(0) - target).norm()


def test_temporal_smoothing_keeps_constants_and_damps_jitter():
    constant = torch.full((1, 20, 3), 0.7)
    torch.testing.assert_close(temporal_smooth(constant, 2.0), constant)
    jitter = torch.randn(1, 200, 3, generator=torch.Generator().manual_seed(0))
    smoothed = temporal_smooth(jitter, 2.0)
    assert smoothed.shape == jitter.shape
    assert smoothed.diff(dim=1).abs().mean() < 0.3 * jitter.diff(dim=1).abs().mean()
    assert torch.equal(temporal_smooth(jitter, 0.0), jitter)


def test_trained_sampler_is_diverse_and_stays_near_the_data():
    torch.manual_seed(0)
    centres = 2.0 * torch.randn(4, 90)
    data = centres[torch.arange(2000) % 4] + 0.1 * torch.randn(2000, 90)
    config = replace(TINY_PSS, prototypes=4, noise_dim=4, hidden=64, smoothing_sigma=0.0)
    sampler = PrototypicalSampler(config, feature_dim=90)
    sampler.prototypes.bank = data[:4].clone()  # one frame of each cluster (features = hands)
    optimizer = torch.optim.Adam(
        [*sampler.header.parameters(), *sampler.generator.parameters()], lr=3e-3
    )
    generator = torch.Generator().manual_seed(0)
    for _ in range(300):
        batch = data[torch.randint(0, 2000, (128,), generator=generator)]
        losses = sampler.losses(batch, batch, generator)
        optimizer.zero_grad()
        (losses.generator + losses.header).backward()
        assert abs(float(losses.prior_energy)) < 10  # the regularised energies stay bounded
        optimizer.step()
    query = data[:1].expand(1, 16, 90)  # 16 frames near centre 0
    samples = sampler.sample(query, torch.Generator().manual_seed(1))[0]  # (16, 90)
    spread = torch.pdist(samples).mean()
    nearest = torch.cdist(samples, data).min(dim=1).values
    between = torch.pdist(centres).min()
    assert spread > 0.01  # the K samples differ
    assert nearest.max() < 0.1 * between  # every sample lies near the data
    assert (samples - centres[0]).norm(dim=-1).max() < 0.1 * between  # of its own cluster
