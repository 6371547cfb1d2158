"""The learning-rate schedule of a training stage (``OptimConfig.warmup_steps`` / ``lr_decay``)."""

import itertools
import math

import pytest
import torch

from both2hands.training.config import OptimConfig
from both2hands.training.loop import _lr_schedule


def _rates(optim: OptimConfig, steps: int) -> list[float]:
    parameter = torch.nn.Parameter(torch.zeros(1))
    optimizer = torch.optim.SGD([parameter], lr=optim.lr)
    schedule = _lr_schedule(optimizer, optim, steps)
    rates = []
    for _ in range(steps):
        rates.append(optimizer.param_groups[0]["lr"])
        optimizer.step()
        schedule.step()
    return rates


def test_constant_schedule_warms_up_then_stays():
    rates = _rates(OptimConfig(lr=0.1, warmup_steps=4), 10)
    assert rates[:4] == pytest.approx([0.025, 0.05, 0.075, 0.1])
    assert rates[4:] == pytest.approx([0.1] * 6)


def test_cosine_schedule_decays_to_zero_after_the_warm_up():
    rates = _rates(OptimConfig(lr=0.1, warmup_steps=4, lr_decay="cosine"), 14)
    assert rates[:5] == pytest.approx([0.0, 0.025, 0.05, 0.075, 0.1])
    # Halfway through the 10 decay steps the cosine is at half the peak.
    assert rates[9] == pytest.approx(0.05)
    assert rates[13] == pytest.approx(0.1 * 0.5 * (1 + math.cos(math.pi * 9 / 10)))
    assert all(a > b for a, b in itertools.pairwise(rates[4:]))


def test_unknown_decay_is_refused():
    with pytest.raises(ValueError, match="optim.lr_decay must be 'constant' or 'cosine'"):
        OptimConfig(lr_decay="linear")
