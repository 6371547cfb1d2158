"""Batched branch generation: the blended row is the pipeline's output; shapes, padding, errors."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from both2hands.checkpoint import load_model_folder
from both2hands.evaluation.generation import (
    GENERATED_ROWS,
    Condition,
    generate_global_rows,
    generate_rows,
)
from both2hands.generation import HandRequest, SamplingSettings, generate_hands
from both2hands.motion import load_clips
from both2hands.pipeline import Both2HandsPipeline


@pytest.fixture(scope="module")
def pipeline(tiny_model):
    return Both2HandsPipeline.from_pretrained(tiny_model)


@pytest.fixture(scope="module")
def clips(tiny_dataset):
    return load_clips(tiny_dataset, "test")


@pytest.mark.parametrize("longest", [False, True], ids=["one window", "cross-faded windows"])
def test_blended_row_is_the_pipeline_output(pipeline, clips, longest) -> None:
    clip = (
        max(clips, key=lambda c: c.num_frames)
        if longest
        else min(clips, key=lambda c: c.num_frames)
    )
    assert (clip.num_frames > pipeline.model.config.window) == longest
    text = clip.texts["hand"][0]
    kwargs = dict(num_samples=2, seed=4, sampler="dpm", num_steps=3)
    expected = pipeline(text=text, body=clip, **kwargs).hand_pose
    rows = generate_rows(
        pipeline.model, pipeline.text_encoder.encode([text]), [Condition(clip, text)], **kwargs
    )
    np.testing.assert_allclose(rows["both2hands"][0].reshape(expected.shape), expected, atol=1e-5)


def test_many_conditions_of_different_lengths_in_one_batch(tiny_model, pipeline, clips) -> None:
    conditions = [Condition(clip, clip.texts["hand"][1]) for clip in clips[:5]]
    embeddings = pipeline.text_encoder.encode([c.text for c in conditions])
    model = load_model_folder(tiny_model)
    rows = generate_rows(model, embeddings, conditions, num_samples=3, sampler="ddim", num_steps=2)
    assert set(rows) == set(GENERATED_ROWS)
    for row in GENERATED_ROWS:
        for condition, hands in zip(conditions, rows[row], strict=True):
            assert hands.shape == (3, condition.motion.num_frames, 30, 3)
            assert np.isfinite(hands).all()
    again = generate_rows(model, embeddings, conditions, num_samples=3, sampler="ddim", num_steps=2)
    np.testing.assert_array_equal(again["text_branch"][2], rows["text_branch"][2])
    assert not np.allclose(rows["body_branch"][0][0], rows["body_branch"][0][1])


def test_clips_at_another_frame_rate_are_refused(tiny_model, pipeline, clips) -> None:
    other = replace(clips[0], fps=60.0)
    with pytest.raises(ValueError, match="60.0 fps; the model runs at 30.0 fps"):
        generate_rows(
            load_model_folder(tiny_model),
            pipeline.text_encoder.encode(["a"]),
            [Condition(other, "a")],
        )


def test_a_previous_body_branch_is_blended_with_new_texts(tiny_model, pipeline, clips) -> None:
    """``body_branch``: the body denoiser is not run; the given hands are the body branch
    (through the window frames and back) and the text branch is what a text-only run draws."""
    model = load_model_folder(tiny_model)
    longest = max(clips, key=lambda c: c.num_frames)  # several windows, cross-faded
    chosen = [longest, *clips[:2]]
    texts = [clip.texts["hand"][0] for clip in chosen]
    others = texts[1:] + texts[:1]
    kwargs = dict(sampler="ddim", num_steps=2, seed=7)

    def conditions(sentences):
        return [Condition(c, t) for c, t in zip(chosen, sentences, strict=True)]

    first = generate_global_rows(
        model, pipeline.text_encoder.encode(texts), conditions(texts), **kwargs
    )
    denoiser = model.networks["body_denoiser"]

    def refuse(*args, **kwargs):
        raise AssertionError("the body denoiser ran")

    denoiser.forward = refuse
    try:
        again = generate_global_rows(
            model,
            pipeline.text_encoder.encode(others),
            conditions(others),
            body_branch=[hands.body_branch for hands in first.hands],
            **kwargs,
        )
    finally:
        del denoiser.forward
    settings = SamplingSettings("ddim", 2)
    text_only = generate_hands(
        model,
        [
            HandRequest(body, pipeline.text_encoder.encode([text]), body_denoiser=False)
            for body, text in zip(first.bodies, others, strict=True)
        ],
        1,
        settings,
        7,
        "batch",
    )
    for before, after, alone in zip(first.hands, again.hands, text_only, strict=True):
        torch.testing.assert_close(after.body_branch, before.body_branch, atol=1e-4, rtol=0)
        torch.testing.assert_close(after.text_branch, alone.text_branch)
        assert not torch.allclose(after.both2hands, before.both2hands, atol=1e-3)
    local = again.local(model, "both2hands")
    assert [hands.shape for hands in local] == [(1, c.num_frames, 30, 3) for c in chosen]
    with pytest.raises(ValueError, match="body_branch: one tensor per condition, got 1 for 3"):
        generate_global_rows(
            model,
            pipeline.text_encoder.encode(others),
            conditions(others),
            body_branch=[first.hands[0].body_branch],
        )
