"""Hostile training recipes: one line naming the file and the key, exit 2, no run folder."""

from __future__ import annotations

from pathlib import Path

import pytest

from both2hands.cli import main

REPO = Path(__file__).resolve().parents[2]

RECIPE_CASES = {
    "checkpoint_every zero": ("checkpoint_every: 0\n", ["checkpoint_every", "above 0"]),
    "log_every zero": ("log_every: 0\n", ["log_every", "above 0"]),
    "batch_size zero": ("optim: {batch_size: 0}\n", ["optim", "batch_size", "above 0"]),
    "batch_size fractional": ("optim: {batch_size: 4.5}\n", ["optim.batch_size", "an integer"]),
    "lr a word": ("optim: {lr: fast}\n", ["optim.lr", "a finite number", "'fast'"]),
    "lr nan": ("optim: {lr: .nan}\n", ["optim.lr", "a finite number", "nan"]),
    "lr negative": ("optim: {lr: -1.0e-4}\n", ["optim", "lr", "above 0"]),
    "stride zero": ("data: {stride: 0}\n", ["data", "stride", "above 0"]),
    "mixed_precision fp16": ("mixed_precision: fp16\n", ["mixed_precision", "'bf16'", "fp16"]),
    "seed negative": ("seed: -3\n", ["seed", "-3"]),
    "ema_decay past 1": ("optim: {ema_decay: 1.5}\n", ["optim", "ema_decay"]),
    "python tag": ("seed: !!python/object/apply:os.system ['true']\n", ["line 2", "python/object"]),
    "syntax error": ("optim: {lr: [1e-4\n", ["not a valid YAML/JSON config", "line"]),
    "section a list": ("optim: [1, 2]\n", ["optim", "a mapping"]),
}


@pytest.mark.parametrize("case", sorted(RECIPE_CASES))
def test_bad_recipe_is_one_line_naming_file_and_key(tmp_path, capsys, assert_refused, case):
    text, names = RECIPE_CASES[case]
    recipe = tmp_path / "recipe.yaml"
    recipe.write_text(f"output_dir: {tmp_path / 'run'}\n{text}")
    code = main(["train", "--config", str(recipe), "--quiet"])
    assert_refused(code, capsys.readouterr().err, "both2hands train: error:", str(recipe), *names)
    assert sorted(path.name for path in tmp_path.iterdir()) == ["recipe.yaml"]


def test_failure_after_loading_leaves_no_run_folder(tmp_path, capsys, assert_refused):
    recipe = tmp_path / "recipe.yaml"
    recipe.write_text(f"output_dir: {tmp_path / 'run'}\ndata: {{source: {tmp_path / 'none'}}}\n")
    code = main(["train", "--config", str(recipe), "--quiet"])
    assert_refused(code, capsys.readouterr().err, str(tmp_path / "none"))
    assert not (tmp_path / "run").exists()


def test_the_both57m_recipe_of_the_docs_loads_and_reads_its_clips(tmp_path, both57m_example_path):
    from both2hands.training import load_train_config
    from both2hands.training.loop import _load_motions

    docs = (REPO / "docs" / "training.md").read_text()
    section = docs[docs.index("## Training on BOTH57M") :]
    block = section[
        section.index("```yaml\n") + 8 : section.index("```\n", section.index("```yaml"))
    ]
    recipe = tmp_path / "both57m.yaml"
    recipe.write_text(
        block.replace(
            "base: both2hands/paper.yaml", f"base: {REPO / 'configs/both2hands/paper.yaml'}"
        ).replace("/data/BOTH57M/train.p", str(both57m_example_path))
    )
    config = load_train_config(recipe)
    assert config.data.source == str(both57m_example_path) and config.mixed_precision == "bf16"
    assert config.model.text_encoder["name"] == "clip-vit-l-14"
    assert len(_load_motions(config)) == 10
