"""Training windows in canonical frames: a clip moved anywhere gives the same training batch."""

import math

import numpy as np
import torch

from both2hands.geometry import Skeleton
from both2hands.motion.demo import demo_motion
from both2hands.training.data import FeatureBank


def _yaw(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _bank(clips, **kwargs) -> FeatureBank:
    clips = [clip.__class__(**{**vars(clip), "texts": {"hand": ["a fist"]}}) for clip in clips]
    return FeatureBank(clips, Skeleton.default(), window=12, stride=6, **kwargs)


def test_canonical_windows_do_not_depend_on_place_heading_or_up_axis():
    clip = demo_motion(30)
    moved = clip.moved(_yaw(2.1), np.array([4.0, 0.5, -3.0])).in_up_axis("z")
    reference = _bank([clip], frame="canonical")
    other = _bank([moved], frame="canonical", stats=reference.stats)
    indices = torch.arange(len(reference))
    a = reference.batch(indices, generator=torch.Generator().manual_seed(0))
    b = other.batch(indices, generator=torch.Generator().manual_seed(0))
    stats = dict(reference.stats, body=reference.stats["body"])
    for name, stream in (
        ("body", "body"),
        ("hands_global", "hands_global"),
        ("hands_local", "hands_local"),
    ):
        physical_a = stats[stream].denormalize(getattr(a, name))
        physical_b = stats[stream].denormalize(getattr(b, name))
        torch.testing.assert_close(physical_a, physical_b, atol=1e-4, rtol=0)  # metres, 6D
    # Each window starts at the origin: its first pelvis is where the statistics shift it from.
    first = reference.stats["body"].denormalize(a.body)[:, 0, 0, :3]
    torch.testing.assert_close(first, torch.zeros_like(first), atol=1e-5, rtol=0)


def test_world_windows_only_turn_a_z_up_clip_upright():
    clip = demo_motion(30)
    world = _bank([clip])
    upright = _bank([clip.in_up_axis("z")], stats=world.stats)
    indices = torch.arange(len(world))
    a, b = world.batch(indices), upright.batch(indices)
    physical = world.stats["body"].denormalize
    torch.testing.assert_close(physical(a.body), physical(b.body), atol=1e-4, rtol=0)
    moved = _bank([clip.moved(_yaw(1.0), np.zeros(3))], stats=world.stats)
    assert (physical(moved.batch(indices).body) - physical(a.body)).abs().max() > 0.1  # the turn


def test_canonical_statistics_are_those_of_the_canonical_windows():
    bank = _bank([demo_motion(30), demo_motion(17)], frame="canonical")
    batch = bank.batch(torch.arange(len(bank)))
    real = ~batch.padding
    for name in ("body", "hands_global"):
        values = getattr(batch, name)[real].double()
        # Windows overlap, so frames count more than once here; the mean is still near 0.
        assert values.mean(0).abs().max() < 1.0
    assert bank.stats["body"].shift[0, :3].abs().max() < 1e-6  # every first pelvis at the origin
