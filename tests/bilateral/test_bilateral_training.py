"""The training loop: all four phases on a tiny recipe, export, and exact resume."""

import json
from dataclasses import replace
from pathlib import Path

import torch
from bilateral_helpers import TINY_PSS, TINY_STAGE_ONE

from bilateral.checkpoint import load_bilateral_model, read_info
from bilateral.config import (
    BilateralConfig,
    BilateralTrainConfig,
    DataConfig,
    PhaseConfig,
    load_bilateral_train_config,
)
from bilateral.training import train

CONFIGS = Path(__file__).resolve().parents[2] / "configs" / "bilateral"


def _recipe(dataset, output) -> BilateralTrainConfig:
    return BilateralTrainConfig(
        model=BilateralConfig(stage_one=TINY_STAGE_ONE, pss=TINY_PSS),
        data=DataConfig(source=str(dataset)),
        autoencoders=PhaseConfig(steps=3, lr=1e-3, batch_size=64),
        stage_one=PhaseConfig(steps=3, lr=1e-3, batch_size=4),
        stage_two=PhaseConfig(steps=3, lr=1e-3, batch_size=64),
        prototype_frames=200,
        log_every=1,
        checkpoint_every=2,
        output_dir=str(output),
    )


def _weights(folder):
    model = load_bilateral_model(folder)
    return {f"{n}.{k}": v for n, m in model.networks.items() for k, v in m.state_dict().items()}


def test_training_runs_every_phase_and_exports(bilateral_dataset, tmp_path):
    folder = train(_recipe(bilateral_dataset, tmp_path / "run"), show_progress=False)
    records = [json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").open()]
    assert [r["phase"] for r in records] == ["autoencoders"] * 3 + ["stage_one"] * 3 + [
        "stage_two"
    ] * 3
    assert all(torch.isfinite(torch.tensor(r["loss"])) for r in records)
    assert {"rec", "perc", "dis", "adv", "disc"} <= set(records[4])
    assert read_info(folder)["steps"] == 9
    model = load_bilateral_model(folder)
    # the prototype memory was filled with perceptual features of real frames, not noise
    bank = model.networks["sampler"].prototypes.bank
    assert bank.abs().max() < 100 and bank.std() > 0


def test_resumed_run_equals_the_uninterrupted_one(bilateral_dataset, tmp_path):
    whole = train(_recipe(bilateral_dataset, tmp_path / "whole"), show_progress=False)
    recipe = _recipe(bilateral_dataset, tmp_path / "parts")
    train(recipe, show_progress=False, stop_after=4)  # killed after the step-4 checkpoint
    resumed = train(recipe, show_progress=False)
    lines = (tmp_path / "parts" / "metrics.jsonl").read_text().splitlines()
    assert [json.loads(line)["step"] for line in lines] == list(range(1, 10))  # one log, no gap
    train(recipe, show_progress=False, resume=False)  # a fresh run replaces the log
    assert len((tmp_path / "parts" / "metrics.jsonl").read_text().splitlines()) == 9
    first, second = _weights(whole), _weights(resumed)
    assert first.keys() == second.keys()
    for key in first:
        torch.testing.assert_close(first[key], second[key], msg=key)


def test_shipped_recipes_load(tmp_path):
    for name in ("default", "paper"):
        config = load_bilateral_train_config(CONFIGS / f"{name}.yaml")
        assert config.model.window == 64
    paper = load_bilateral_train_config(CONFIGS / "paper.yaml")
    assert paper.model.stage_one.dim == 128 and paper.stage_one.lr == 3e-3
    assert paper.stage_one.batch_size == 64 and paper.model.stage_one.dis_weight == 0.5
    assert replace(paper.model.pss).prior_step_size == 0.4


def test_unknown_key_names_the_key_and_the_file(tmp_path):
    import pytest

    from both2hands.config import ConfigError

    path = tmp_path / "bad.yaml"
    path.write_text("model:\n  stage_one:\n    srm_slot: 3\n")
    with pytest.raises(ConfigError, match=r"bad.yaml.*'model.stage_one.srm_slot'"):
        load_bilateral_train_config(path)


def test_cosine_schedule_decays_to_zero_over_the_phase(bilateral_dataset, tmp_path):
    phase = PhaseConfig(steps=4, lr=1e-3)
    rates = [phase.learning_rate(step) for step in range(4)]
    assert rates[0] == 1e-3 and rates[2] == 0.5e-3 and rates[3] < rates[2]
    assert PhaseConfig(steps=4, lr=1e-3, schedule="constant").learning_rate(3) == 1e-3
    train(_recipe(bilateral_dataset, tmp_path / "run"), show_progress=False)
    records = [json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").open()]
    stage_one = [r["lr"] for r in records if r["phase"] == "stage_one"]
    assert stage_one == [PhaseConfig(steps=3, lr=1e-3).learning_rate(k) for k in range(3)]


def test_training_reads_a_both57m_file(both57m_example_path, tmp_path):
    recipe = _recipe(both57m_example_path, tmp_path / "run")
    one = PhaseConfig(steps=1, lr=1e-3, batch_size=4)
    recipe = replace(recipe, autoencoders=one, stage_one=one, stage_two=one)
    folder = train(recipe, show_progress=False)
    info = read_info(folder)
    assert info["steps"] == 3 and info["windows"] > 0


def test_resume_refuses_a_changed_recipe_in_a_field_that_matters(bilateral_dataset, tmp_path):
    import pytest

    from both2hands.config import ConfigError

    recipe = _recipe(bilateral_dataset, tmp_path / "run")
    train(recipe, show_progress=False, stop_after=4)  # inside stage one
    changed = replace(recipe, stage_one=replace(recipe.stage_one, lr=2e-3))
    with pytest.raises(ConfigError, match=r"stage_one\.lr: 0\.001 saved, 0\.002 now.*--no-resume"):
        train(changed, show_progress=False)
    bigger = replace(recipe, model=replace(recipe.model, window=32), seed=1)
    with pytest.raises(ConfigError, match=r"model\.window: 64 saved, 32 now; seed: 0 saved, 1 now"):
        train(bigger, show_progress=False)
    # The refusals left the run folder as it was.
    assert load_bilateral_train_config(tmp_path / "run" / "config.yaml") == recipe
    # A phase not begun yet, the prototype memory (not built yet) and logging may change: the
    # resumed run ends as that recipe trained from scratch.
    later = replace(
        recipe,
        stage_two=replace(recipe.stage_two, lr=2e-3, steps=2),
        prototype_frames=100,
        log_every=2,
    )
    resumed = train(later, show_progress=False)
    fresh = train(replace(later, output_dir=str(tmp_path / "fresh")), show_progress=False)
    first, second = _weights(fresh), _weights(resumed)
    for key in first:
        torch.testing.assert_close(first[key], second[key], msg=key)
    # Once stage two has begun, its settings are part of the recipe too.
    with pytest.raises(ConfigError, match=r"stage_two\.steps: 2 saved, 3 now"):
        train(replace(later, stage_two=replace(later.stage_two, steps=3)), show_progress=False)
