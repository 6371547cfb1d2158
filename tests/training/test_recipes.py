"""The recipes under configs/: they load, variants hold only what differs from their base, the
stage-2 ablations share the default's stage 1, and recipes of the earlier format still load."""

import json
from pathlib import Path

import pytest
import yaml

from bilateral.config import load_bilateral_train_config
from both2hands.checkpoint import read_model_config
from both2hands.config import BASE_KEY, ConfigError, config_from_dict, config_to_dict
from both2hands.training import STAGE2_FIELDS, TrainConfig, load_train_config
from both2hands.training.run import changed_fields

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
RECIPES = sorted(CONFIGS.rglob("*.yaml"))
ABLATIONS = sorted((CONFIGS / "both2hands" / "ablations").glob("*.yaml"))


def _load(path: Path):
    bilateral = path.is_relative_to(CONFIGS / "bilateral")
    return (load_bilateral_train_config if bilateral else load_train_config)(path)


def _leaves(data: dict, prefix: str = "") -> list[str]:
    keys = []
    for key, value in data.items():
        if isinstance(value, dict):
            keys += _leaves(value, f"{prefix}{key}.")
        else:
            keys.append(f"{prefix}{key}")
    return keys


@pytest.mark.parametrize("path", RECIPES, ids=lambda path: str(path.relative_to(CONFIGS)))
def test_every_recipe_loads_and_round_trips(path):
    # A recipe with an unknown key or an invalid value fails here, not minutes into a run.
    config = _load(path)
    assert config_from_dict(type(config), config_to_dict(config)) == config
    if isinstance(config, TrainConfig):
        assert config.total_steps > 0


@pytest.mark.parametrize(
    "path",
    [path for path in RECIPES if BASE_KEY in yaml.safe_load(path.read_text())],
    ids=lambda path: str(path.relative_to(CONFIGS)),
)
def test_a_variant_sets_only_fields_that_differ_from_its_base(path):
    own = yaml.safe_load(path.read_text())
    base = _load(path.parent / own.pop(BASE_KEY))
    changed = changed_fields(base, _load(path))
    assert sorted(_leaves(own)) == sorted(changed)


@pytest.mark.parametrize("path", ABLATIONS, ids=lambda path: path.name)
def test_each_stage2_ablation_has_the_default_stage1(path):
    default = load_train_config(CONFIGS / "both2hands" / "default.yaml")
    ablation = load_train_config(path)
    differing = [
        key
        for key in changed_fields(default, ablation)
        if key != "output_dir"
        and not any(key == field or key.startswith(f"{field}.") for field in STAGE2_FIELDS)
    ]
    assert differing == []
    assert ablation.stage1 == default.stage1 and ablation.optim == default.optim
    assert ablation.model.text_denoiser == default.model.text_denoiser
    assert ablation.model.body_denoiser == default.model.body_denoiser
    assert ablation.data == default.data and ablation.seed == default.seed


_OLD_FORMAT = """
model:
  text_denoiser: {text_dim: 16, text_tokens: 12, hand_tokens: true, hand_text_layers: 1,
                  summary_loss: 0.5}
  body_denoiser: {body_joints: 22, summary_loss: 0.0}
optim: {lr: 0.001, lr_decay: constant}
data: {stride: 15, mirror: false}
stage1_steps: 7
stage2_steps: 3
stage2_inputs: sampled
stage2_windows: 5
stage2_guidance: 2.0
stage2_sampler: ddim
"""

_NEW_FORMAT = """
model:
  text_denoiser: {text_dim: 16, text_tokens: 12, hand_tokens: true, hand_text_layers: 1,
                  summary_head: true}
  body_denoiser: {body_joints: 22}
optim: {lr: 0.001}
data: {stride: 15}
stage1: {steps: 7, summary_loss: 0.5}
stage2: {steps: 3, inputs: sampled, windows: 5, guidance: 2.0, sampler: ddim}
"""


def test_a_recipe_of_the_earlier_format_loads_in_todays_names(tmp_path):
    # Run folders saved before the stage sections (config.yaml) resume, and old recipes load.
    old, new = tmp_path / "old.yaml", tmp_path / "new.yaml"
    old.write_text(_OLD_FORMAT)
    new.write_text(_NEW_FORMAT)
    assert load_train_config(old) == load_train_config(new)
    both = tmp_path / "both.yaml"
    both.write_text("stage1_steps: 3\nstage1: {steps: 4}\n")
    with pytest.raises(ConfigError, match=r"both\.yaml: both 'stage1_steps' and 'stage1\.steps'"):
        load_train_config(both)
    mirrored = tmp_path / "mirror.yaml"
    mirrored.write_text("data: {mirror: true}\n")
    with pytest.raises(ConfigError, match=r"mirror\.yaml: data\.mirror: True is no longer"):
        load_train_config(mirrored)


def test_the_summary_loss_weight_and_head_go_together(tmp_path):
    recipe = tmp_path / "recipe.yaml"
    recipe.write_text(_NEW_FORMAT.replace("summary_head: true", "summary_head: false"))
    with pytest.raises(ConfigError, match="stage1.summary_loss trains model.text_denoiser"):
        load_train_config(recipe)


def test_a_model_folder_of_the_earlier_format_loads_with_its_summary_head(tmp_path):
    shipped = Path(__file__).resolve().parents[2] / "both2hands" / "assets" / "default_model"
    document = json.loads((shipped / "config.json").read_text())
    # Written before the move: each denoiser held the loss weight instead of the head switch.
    for name, weight in (("text_denoiser", 1.0), ("body_denoiser", 0.0)):
        del document["config"][name]["summary_head"]
        document["config"][name]["summary_loss"] = weight
    (tmp_path / "config.json").write_text(json.dumps(document))
    config = read_model_config(tmp_path)
    assert config.text_denoiser.summary_head and not config.body_denoiser.summary_head
    assert config == read_model_config(shipped)
