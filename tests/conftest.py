"""Shared test fixtures: the real sample files (see scripts/get_test_data.py) and helpers."""

from __future__ import annotations

import importlib.util
import os
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


def _load_script(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, REPO_ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up while the script runs
    spec.loader.exec_module(module)
    return module


TEST_DATA = _load_script("get_test_data")


def sample_file(name: str) -> Path:
    """Return the path of the real sample file ``name`` (a key of ``TEST_DATA.TEST_FILES``).

    The file comes from ../shared/fixtures or the download cache, checked by SHA-256. When it is
    in neither, the test is skipped with how to get it; under CI (``CI=true``) it fails instead, so
    CI can never pass by skipping. A wrong checksum always fails.
    """
    try:
        path, where = TEST_DATA.locate(name)
    except TEST_DATA.ChecksumError as error:
        pytest.fail(str(error), pytrace=False)
    if path is None:
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail(f"CI needs the sample file: {where}", pytrace=False)
        pytest.skip(where)
    return path


@pytest.fixture(scope="session")
def test_data() -> ModuleType:
    """Return scripts/get_test_data.py as a module, with ``sample_file`` of this conftest."""
    TEST_DATA.sample_file = sample_file
    return TEST_DATA


@pytest.fixture(scope="session")
def amass_sample_path() -> Path:
    """Return the path of the real AMASS SMPL+H sample (601 frames at 120 fps)."""
    return sample_file("amass_sample")


@pytest.fixture(scope="session")
def both57m_example_path() -> Path:
    """Return the path of the real 10-clip BOTH57M example pickle."""
    return sample_file("both57m_example")


@pytest.fixture(scope="session")
def load_script() -> Callable[[str], ModuleType]:
    """Return a loader of ``scripts/<name>.py`` as a module (the scripts are not a package)."""
    return _load_script


def write_tiny_model(
    folder: Path,
    window: int = 40,
    seed: int = 0,
    frame: str = "world",
    joint_limits: tuple[float, ...] | None = None,
    text_denoiser: dict | None = None,
) -> Path:
    """Write a model folder of tiny random networks (tiny-clip text encoder) and return it;
    ``text_denoiser`` sets further fields of the text denoiser's ``DenoiserConfig``."""
    import torch

    from both2hands.checkpoint import ModelConfig, build_networks, save_model_folder
    from both2hands.geometry import NormalizationStats, Skeleton
    from both2hands.models import BlenderConfig, DenoiserConfig
    from both2hands.motion.demo import demo_motion

    torch.manual_seed(seed)
    tiny = dict(latent_dim=16, num_layers=1, num_heads=2, ff_dim=16)
    config = ModelConfig(
        body_denoiser=DenoiserConfig(body_joints=22, **tiny),
        text_denoiser=DenoiserConfig(text_dim=16, **tiny, **(text_denoiser or {})),
        blender=BlenderConfig(**tiny),
        text_encoder={"name": "tiny-clip"},
        window=window,
        frame=frame,
        joint_limits=joint_limits,
    )
    networks = build_networks(config)
    features = demo_motion(60).features(Skeleton.default())
    stats = {
        "body": NormalizationStats.fit(features.body_global),
        "hands_global": NormalizationStats.fit(features.hands_global),
        "hands_local": NormalizationStats.fit(features.hands_local),
    }
    return save_model_folder(folder, config, networks, stats, Skeleton.default())


@pytest.fixture(scope="session")
def tiny_model_folder(tmp_path_factory) -> Path:
    """Return a model folder of tiny random networks with a 40-frame window."""
    return write_tiny_model(tmp_path_factory.mktemp("tiny_model") / "model")


@pytest.fixture(scope="session")
def tiny_model_writer() -> Callable[..., Path]:
    """Return ``write_tiny_model`` (a fixture: test modules cannot import a conftest)."""
    return write_tiny_model


def write_tiny_dataset(
    folder: Path,
    num_clips: int,
    seed: int,
    max_frames: int,
    val: float,
    test: float,
    heldout: float,
) -> Path:
    """Write a synthetic dataset of short clips (20 to ``max_frames`` frames) and return it."""
    from both2hands.motion.synthetic import SynthConfig, write_dataset

    config = SynthConfig(
        min_frames=20,
        max_frames=max_frames,
        val_fraction=val,
        test_fraction=test,
        heldout_fraction=heldout,
    )
    write_dataset(folder, num_clips=num_clips, seed=seed, config=config)
    return folder


@pytest.fixture(scope="session")
def tiny_dataset_writer() -> Callable[..., Path]:
    """Return ``write_tiny_dataset`` (a fixture: test modules cannot import a conftest)."""
    return write_tiny_dataset


def _assert_refused(code: int, stderr: str, *names: str) -> str:
    """Check a refused command: exit 2, one stderr line naming each of ``names``; return it."""
    lines = stderr.splitlines()
    assert code == 2, stderr
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr
    for name in names:
        assert name in lines[0], (name, lines[0])
    return lines[0]


@pytest.fixture(scope="session")
def assert_refused() -> Callable[..., str]:
    """Return ``assert_refused(code, stderr, *names)``: the exit status is 2 and stderr is one
    line that names each of ``names`` (the file, key or flag), with no traceback."""
    return _assert_refused


@pytest.fixture
def timed_pipeline(tmp_path_factory):
    """Return ``(pipeline, told)``: a tiny model with timing bins (its own temperature 0) whose
    timing head's most likely bin is 7 for every text and hand (e / (9 + e) = 0.23 of a draw at
    temperature 1), and the list each text-denoiser call appends the bins it was told to."""
    import torch

    from both2hands.pipeline import Both2HandsPipeline

    reader = dict(text_tokens=12, hand_tokens=True, frames_per_token=2, hand_text_layers=1)
    folder = write_tiny_model(
        tmp_path_factory.mktemp("timed_model") / "model",
        text_denoiser={**reader, "timing_bins": 10, "timing_temperature": 0.0},
    )
    pipe = Both2HandsPipeline.from_pretrained(folder)
    denoiser = pipe.model.networks["text_denoiser"]
    with torch.no_grad():
        denoiser.timing_head.weight.zero_()
        denoiser.timing_head.bias.copy_(torch.tensor([0.0] * 7 + [1.0, 0, 0]))
    told = []
    denoiser.register_forward_pre_hook(
        lambda module, args, kwargs: told.append(kwargs["timing"]), with_kwargs=True
    )
    return pipe, told
