"""Stage 2 started from another run's stage 1 (``train(init_from=...)``, ``--init-from``), on the
shipped recipes shrunk to tiny sizes: the default's stage 1, then each stage-2 ablation."""

import shutil
from dataclasses import replace
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file

from both2hands.checkpoint import load_model_folder
from both2hands.cli import main
from both2hands.config import ConfigError
from both2hands.geometry.joint_limits import joint_limits_of
from both2hands.motion.demo import demo_motion
from both2hands.training import train
from both2hands.training.run import read_progress

CONFIGS = Path(__file__).resolve().parents[2] / "configs" / "both2hands"
CLIPS = [demo_motion(60), demo_motion(45)]


def _weights(model_dir: Path) -> dict[str, torch.Tensor]:
    return {
        f"{name}.{key}": value
        for name in ("body_denoiser", "text_denoiser", "blender")
        for key, value in load_file(str(model_dir / f"{name}.safetensors")).items()
    }


@pytest.fixture(scope="module")
def stage1_run(tmp_path_factory, tiny_recipe) -> Path:
    """Return a tiny default run saved at the end of its stage 1."""
    output = tmp_path_factory.mktemp("stage1") / "run"
    config = tiny_recipe("default.yaml", output)
    train(config, CLIPS, show_progress=False, stop_after=config.stage1.steps)
    return output


@pytest.mark.parametrize(
    "ablation", sorted(path.name for path in (CONFIGS / "ablations").glob("*.yaml"))
)
def test_each_stage2_ablation_trains_from_the_default_stage1(
    stage1_run, tmp_path, ablation, tiny_recipe
):
    config = tiny_recipe(f"ablations/{ablation}", tmp_path / "run")
    model_dir = train(config, CLIPS, show_progress=False, init_from=stage1_run)
    loaded = load_model_folder(model_dir)
    # The recipe's model, with the joint limits of its training clips filled in.
    limits = joint_limits_of([clip.hand_pose for clip in CLIPS])
    assert loaded.config == replace(config.model, joint_limits=limits)
    # Its denoisers are the default run's, frozen: stage 2 trained only the blender.
    stage1 = load_model_folder(stage1_run / "model").networks
    for name in ("body_denoiser", "text_denoiser"):
        for key, value in stage1[name].state_dict().items():
            torch.testing.assert_close(loaded.networks[name].state_dict()[key], value)
    steps = [line for line in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    assert len(steps) == config.total_steps  # the stage-1 log came along


def test_init_from_ends_as_training_the_ablation_from_scratch(stage1_run, tmp_path, tiny_recipe):
    # No hand projection: another blender (residual none), trained on the local hands. Its
    # blender starts from its own initialisation, not the default run's.
    scratch = train(
        tiny_recipe("ablations/no_hand_projection.yaml", tmp_path / "scratch"), CLIPS, False
    )
    branched = tiny_recipe("ablations/no_hand_projection.yaml", tmp_path / "branched")
    train(branched, CLIPS, show_progress=False, init_from=stage1_run, stop_after=5)
    # Killed inside stage 2: the run resumes from its own state (init_from no longer applies).
    resumed = train(branched, CLIPS, show_progress=False, init_from=stage1_run)
    expected, actual = _weights(scratch), _weights(resumed)
    assert expected.keys() == actual.keys()
    for key in expected:
        torch.testing.assert_close(actual[key], expected[key], atol=0, rtol=0, msg=key)


def test_init_from_a_finished_run_ends_as_from_its_stage1(stage1_run, tmp_path, tiny_recipe):
    # The default run trained to its end: stage 2 froze its denoisers and their EMA, so a variant
    # started from the finished run has the same weights as one started from its stage-1 state.
    finished = tmp_path / "finished"
    shutil.copytree(stage1_run, finished)
    train(tiny_recipe("default.yaml", finished), CLIPS, show_progress=False)
    assert read_progress(finished)["step"] == tiny_recipe("default.yaml", finished).total_steps
    ablation = "ablations/no_hand_projection.yaml"
    quiet = {"show_progress": False}
    from_stage1 = train(tiny_recipe(ablation, tmp_path / "a"), CLIPS, init_from=stage1_run, **quiet)
    from_finished = train(tiny_recipe(ablation, tmp_path / "b"), CLIPS, init_from=finished, **quiet)
    expected, actual = _weights(from_stage1), _weights(from_finished)
    assert expected.keys() == actual.keys()
    for key in expected:
        torch.testing.assert_close(actual[key], expected[key], atol=0, rtol=0, msg=key)
    log = (tmp_path / "b" / "metrics.jsonl").read_text().splitlines()
    assert (
        len(log) == tiny_recipe(ablation, tmp_path / "b").total_steps
    )  # the stage-1 lines only came


def test_init_from_refuses_another_stage1_recipe_or_a_run_before_its_end(
    stage1_run, tmp_path, tiny_recipe
):
    other = tiny_recipe("default.yaml", tmp_path / "lr", seed=1)
    with pytest.raises(ConfigError, match=r"another stage-1 recipe \(seed: 0 there, 1 here\)"):
        train(other, CLIPS, show_progress=False, init_from=stage1_run)
    assert not (tmp_path / "lr").exists()  # refused before anything was written
    short = tmp_path / "short"
    train(tiny_recipe("default.yaml", short), CLIPS, show_progress=False, stop_after=2)
    with pytest.raises(
        ConfigError, match=r"at step 2, before the end of its stage 1.*--stop-after 3"
    ):
        train(
            tiny_recipe("default.yaml", tmp_path / "x"), CLIPS, show_progress=False, init_from=short
        )
    with pytest.raises(ConfigError, match="not a run folder with a saved state"):
        train(
            tiny_recipe("default.yaml", tmp_path / "y"),
            CLIPS,
            show_progress=False,
            init_from=tmp_path,
        )


def test_the_train_command_takes_init_from(tmp_path, capsys):
    recipe = tmp_path / "recipe.yaml"
    recipe.write_text(f"base: {CONFIGS / 'default.yaml'}\noutput_dir: {tmp_path / 'run'}\n")
    code = main(["train", "--config", str(recipe), "--init-from", str(tmp_path), "--quiet"])
    error = capsys.readouterr().err
    assert code == 2 and "not a run folder with a saved state" in error and error.count("\n") == 1
