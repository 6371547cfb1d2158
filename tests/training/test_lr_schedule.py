"""The learning-rate schedule of a training stage (``OptimConfig.warmup_steps``)."""

import pytest
import torch

from both2hands.config import ConfigError
from both2hands.training import load_train_config
from both2hands.training.config import OptimConfig
from both2hands.training.loop import _lr_schedule


def _rates(optim: OptimConfig, steps: int) -> list[float]:
    parameter = torch.nn.Parameter(torch.zeros(1))
    optimizer = torch.optim.SGD([parameter], lr=optim.lr)
    schedule = _lr_schedule(optimizer, optim)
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


def test_the_removed_cosine_decay_is_refused_and_its_old_default_dropped(tmp_path):
    recipe = tmp_path / "recipe.yaml"
    recipe.write_text("optim: {lr: 0.1, lr_decay: constant}\n")
    assert load_train_config(recipe).optim == OptimConfig(lr=0.1)
    recipe.write_text("optim: {lr: 0.1, lr_decay: cosine}\n")
    with pytest.raises(ConfigError, match=r"recipe\.yaml: optim\.lr_decay: 'cosine' is no longer"):
        load_train_config(recipe)
