"""The generation pipeline with a tiny random model: shapes, rates, windows, determinism, files."""

import numpy as np
import pytest
import torch

from both2hands.geometry import Skeleton
from both2hands.motion import load_amass, resample
from both2hands.motion.demo import demo_motion
from both2hands.motion.windows import generation_starts
from both2hands.pipeline import Both2HandsPipeline


@pytest.fixture(scope="module")
def pipeline(tiny_model_folder):
    return Both2HandsPipeline.from_pretrained(tiny_model_folder)


def test_text_and_body_gives_input_length_and_rate(pipeline, amass_sample_path):
    body = load_amass(amass_sample_path).slice(0, 200)  # 200 frames at 120 fps -> 50 at 30 fps
    result = pipeline(
        text="make a fist", body=body, num_samples=2, seed=0, sampler="ddim", num_steps=3
    )
    assert result.hand_pose.shape == (2, 200, 90)
    assert result.hands_global.shape == (2, 200, 30, 9)
    assert np.isfinite(result.hand_pose).all()
    motion = result.motions[0]
    assert motion.fps == 120.0 and motion.num_frames == 200
    # The body and every other key are the input's own; only the hands are new.
    np.testing.assert_array_equal(motion.body_pose, body.body_pose)
    np.testing.assert_array_equal(motion.root_translation, body.root_translation)
    assert motion.extras.keys() == body.extras.keys()
    assert not np.allclose(result.hand_pose[0], result.hand_pose[1])  # two different samples


def test_same_seed_same_result_other_seed_differs(pipeline):
    body = demo_motion(30)
    kwargs = dict(text="wave", body=body, sampler="dpm", num_steps=4)
    first, second = pipeline(seed=3, **kwargs), pipeline(seed=3, **kwargs)
    np.testing.assert_array_equal(first.hand_pose, second.hand_pose)
    assert not np.allclose(first.hand_pose, pipeline(seed=4, **kwargs).hand_pose)


def test_bfloat16_precision_is_close_to_float32(pipeline):
    kwargs = dict(text="wave", body=demo_motion(30), sampler="dpm", num_steps=4, seed=3)
    full, half = pipeline(**kwargs), pipeline(precision="bfloat16", **kwargs)
    assert half.hand_pose.dtype == full.hand_pose.dtype
    difference = np.abs(half.hand_pose - full.hand_pose)
    assert 0 < difference.max() < 0.2  # radians; the same hands up to bfloat16 rounding
    with pytest.raises(ValueError, match="precision must be one of float32, bfloat16"):
        pipeline(precision="float16", **kwargs)


def test_body_only_and_batched_conditions(pipeline):
    body_only = pipeline(body=demo_motion(30), sampler="ddim", num_steps=2)
    assert body_only.hand_pose.shape == (1, 30, 90)
    results = pipeline(
        text=["make a fist", "point"], body=demo_motion(30), sampler="ddim", num_steps=2
    )
    assert isinstance(results, list) and len(results) == 2
    with pytest.raises(ValueError, match="2 texts and 3 bodies"):
        pipeline(text=["a", "b"], body=[demo_motion(10)] * 3)


def test_long_input_is_windowed_without_seams(pipeline, monkeypatch):
    # Make each window's hands disagree: window k bends every finger joint by 0.1 k rad about x.
    # Joined without cross-fading, consecutive windows would differ by 0.1 rad at their border.
    calls = []

    def disagreeing_windows(model, diffusion, requests, chunk, *args, **kwargs):
        count, frames = len(chunk), max(w.length for w in chunk)
        offset = len(calls)
        calls.append(count)
        angle = 0.1 * (torch.arange(count) + offset)
        rotation = torch.zeros(count, 3, 3)
        rotation[:, 0, 0] = 1
        rotation[:, 1, 1] = rotation[:, 2, 2] = torch.cos(angle)
        rotation[:, 1, 2], rotation[:, 2, 1] = -torch.sin(angle), torch.sin(angle)
        hands = torch.zeros(count, 1, frames, 30, 9)
        hands[..., 3:] = rotation[:, None, None, None, :2, :].reshape(count, 1, 1, 1, 6)
        return {"both2hands": hands}, None  # the rows, in the windows' own frames

    monkeypatch.setattr("both2hands.generation._sample_batch", disagreeing_windows)
    monkeypatch.setattr("both2hands.pipeline._WINDOWS_PER_CHUNK", 2)  # several chunks, too
    result = pipeline(
        text="open and close", body=demo_motion(150, fps=30.0), sampler="ddim", num_steps=2
    )
    assert sum(calls) == len(generation_starts(150, 40)) == 5 and len(calls) == 3
    rotations = result.hands_global[0, :, 0, 3:]  # (frames, 6) of one joint
    jumps = (rotations[1:] - rotations[:-1]).norm(dim=-1)
    # A 0.1 rad disagreement spread over the 10-frame cross-fade: steps of about 0.1 / 11.
    assert jumps.max() < 0.1 / 5


def test_save_writes_one_file_per_sample(pipeline, tmp_path):
    result = pipeline(text="fist", body=demo_motion(20), num_samples=2, sampler="ddim", num_steps=2)
    paths = result.save(tmp_path / "hands.npz")
    assert [p.name for p in paths] == ["hands_000.npz", "hands_001.npz"]
    reloaded = load_amass(paths[1])
    np.testing.assert_allclose(reloaded.hand_pose.reshape(20, 90), result.hand_pose[1], atol=1e-6)


def test_bad_conditions(pipeline):
    with pytest.raises(ValueError, match="at least 2"):
        pipeline(text="fist", body=demo_motion(20).slice(0, 1))
    with pytest.raises(ValueError, match="num_samples"):
        pipeline(text="fist", body=demo_motion(20), num_samples=0)


def test_resampling_helper_keeps_length(amass_sample_path):
    motion = load_amass(amass_sample_path).slice(0, 101)
    back = resample(resample(motion, 30.0), motion.fps, num_frames=motion.num_frames)
    assert back.num_frames == 101


def test_text_only_runs_on_a_neutral_body(pipeline):
    result = pipeline(text="make a fist", num_frames=45, sampler="ddim", num_steps=2)
    assert result.hand_pose.shape == (1, 45, 90)
    body = result.motions[0]
    joints = body.features(Skeleton.default()).body_global[:, :, :3]
    assert torch.all(joints[:, 20, 1] < joints[:, 16, 1])  # left wrist below the left shoulder
    assert torch.all(joints[:, 21, 1] < joints[:, 17, 1])
    assert np.ptp(body.body_pose, axis=0).max() == 0  # still


def test_default_guidance_is_the_models(tiny_model_folder):
    from dataclasses import replace

    pipe = Both2HandsPipeline.from_pretrained(tiny_model_folder)
    torch.nn.init.normal_(pipe.model.networks["text_denoiser"].null_text)  # guidance matters
    kwargs = dict(text="make a fist", body=demo_motion(30), sampler="ddim", num_steps=3, seed=0)
    assert pipe.model.config.guidance == 1.0  # the default: no guidance, as the paper
    plain = pipe(**kwargs).hand_pose
    np.testing.assert_array_equal(plain, pipe(guidance=1.0, **kwargs).hand_pose)
    guided = pipe(guidance=2.5, **kwargs).hand_pose
    assert not np.allclose(plain, guided)
    # A model that declares guidance 2.5 uses it when the call gives none.
    pipe.model = replace(pipe.model, config=replace(pipe.model.config, guidance=2.5))
    np.testing.assert_array_equal(pipe(**kwargs).hand_pose, guided)
    with pytest.raises(ValueError, match="guidance must be a number above 0"):
        pipe(guidance=0.0, **kwargs)
