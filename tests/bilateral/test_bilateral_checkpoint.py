"""Model folders: round trip, refusal of other formats and of corrupt or mismatched files; the
shipped model still predicts what the reference computation does."""

import json

import pytest
import torch
from bilateral_helpers import random_motion, reference_stage_one

from bilateral.checkpoint import (
    BilateralCheckpointError,
    load_bilateral_model,
    save_bilateral_model,
)
from bilateral.data import upper_body
from bilateral.model import NETWORKS


def test_round_trip_keeps_weights_buffers_and_predictions(tiny_bilateral_folder, tmp_path):
    model = load_bilateral_model(tiny_bilateral_folder)
    copy = load_bilateral_model(save_bilateral_model(tmp_path / "copy", model, {"note": 1}))
    for name in NETWORKS:
        for (key, a), (_, b) in zip(
            model.networks[name].state_dict().items(),
            copy.networks[name].state_dict().items(),
            strict=True,
        ):
            assert torch.equal(a, b), key
    motion = random_motion(90)
    assert (model.hand_poses(motion, 2, seed=3) == copy.hand_poses(motion, 2, seed=3)).all()


def test_other_format_is_refused(tiny_bilateral_folder, tmp_path):
    folder = tmp_path / "other"
    folder.mkdir()
    (folder / "config.json").write_text(json.dumps({"format": "both2hands-model", "version": 1}))
    with pytest.raises(BilateralCheckpointError, match="expected 'bilateral-model'"):
        load_bilateral_model(folder)
    with pytest.raises(BilateralCheckpointError, match="not found"):
        load_bilateral_model(tmp_path / "missing")


def test_corrupt_weights_are_named(tiny_bilateral_folder, tmp_path):
    import shutil

    folder = shutil.copytree(tiny_bilateral_folder, tmp_path / "broken")
    (folder / "sampler.safetensors").write_bytes(b"not safetensors")
    with pytest.raises(BilateralCheckpointError, match="sampler.safetensors"):
        load_bilateral_model(folder)


def test_config_that_does_not_match_the_weights_is_refused(tiny_bilateral_folder, tmp_path):
    import shutil

    folder = shutil.copytree(tiny_bilateral_folder, tmp_path / "mismatch")
    document = json.loads((folder / "config.json").read_text())
    document["config"]["stage_one"]["dim"] = 32
    (folder / "config.json").write_text(json.dumps(document))
    with pytest.raises(
        BilateralCheckpointError, match="the config expects|do not match the config"
    ):
        load_bilateral_model(folder)


def test_shipped_model_predicts_as_before_the_fast_inference():
    model = load_bilateral_model()  # bilateral/assets/default_model
    motion = random_motion(100)
    body = model.stats.body.normalize(torch.from_numpy(upper_body(motion)).float()[None, :64])
    network = model.networks["stage_one"]
    with torch.no_grad():
        torch.testing.assert_close(
            network(body).hands, reference_stage_one(network, body), rtol=1e-5, atol=1e-5
        )
