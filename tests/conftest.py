"""Shared test fixtures: paths to the real sample files in ../shared/fixtures (never copied here)."""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED_FIXTURES = REPO_ROOT.parent / "shared" / "fixtures"


def _fixture(relative: str) -> Path:
    path = SHARED_FIXTURES / relative
    if not path.is_file():
        pytest.fail(
            f"missing shared fixture {path}; the repository expects ../shared/fixtures beside it"
        )
    return path


@pytest.fixture(scope="session")
def amass_sample_path() -> Path:
    """Return the path of the real AMASS SMPL+H sample (601 frames at 120 fps)."""
    return _fixture("amass/amass_sample.npz")


@pytest.fixture(scope="session")
def both57m_example_path() -> Path:
    """Return the path of the real 10-clip BOTH57M example pickle."""
    return _fixture("both57m/ExampleDataset.p")


@pytest.fixture(scope="session")
def load_script() -> Callable[[str], ModuleType]:
    """Return a loader of ``scripts/<name>.py`` as a module (the scripts are not a package)."""

    def load(name: str) -> ModuleType:
        spec = importlib.util.spec_from_file_location(name, REPO_ROOT / "scripts" / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module

    return load


def write_tiny_model(folder: Path, window: int = 40, seed: int = 0) -> Path:
    """Write a model folder of tiny random networks (tiny-clip text encoder) and return it."""
    import torch

    from both2hands.checkpoint import ModelConfig, save_model_folder
    from both2hands.geometry import NormalizationStats, Skeleton
    from both2hands.models import BlenderConfig, CrossAttentionBlender, DenoiserConfig, HandDenoiser
    from both2hands.motion.demo import demo_motion

    torch.manual_seed(seed)
    tiny = dict(latent_dim=16, num_layers=1, num_heads=2, ff_dim=16)
    config = ModelConfig(
        body_denoiser=DenoiserConfig(body_joints=22, **tiny),
        text_denoiser=DenoiserConfig(text_dim=16, **tiny),
        blender=BlenderConfig(**tiny),
        text_encoder={"name": "tiny-clip"},
        window=window,
    )
    networks = {
        "body_denoiser": HandDenoiser(config.body_denoiser),
        "text_denoiser": HandDenoiser(config.text_denoiser),
        "blender": CrossAttentionBlender(config.blender),
    }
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
