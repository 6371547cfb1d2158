"""The gesture gate: its breakdowns on hand-made requests and labels; a batched run at tiny size
equals per-request pipeline calls; the script and the CLI entry print it."""

from __future__ import annotations

import numpy as np
import pytest

from both2hands import Both2HandsPipeline
from both2hands.evaluation import GESTURE_NAMES, gate
from both2hands.evaluation.shape_requests import ShapeRequest


def _request(clip: int, hand: int, shape: str) -> ShapeRequest:
    return ShapeRequest(clip, hand, GESTURE_NAMES.index(shape), np.ones(3, dtype=bool))


def test_breakdowns_group_requests_by_what_the_other_hand_is_asked() -> None:
    records = [
        {"spec": {"left": {"kind": "hold", "shape_a": "fist"}, "right": {"kind": "hold", "shape_a": "fist"}}},
        {"spec": {"left": {"kind": "hold", "shape_a": "relaxed"}, "right": {"kind": "transition", "shape_a": "fist", "shape_b": "point"}}},
        {"spec": {"left": {"kind": "wave"}, "right": {"kind": "transition", "shape_a": "fist", "shape_b": "v_sign"}}},
        {"spec": {"left": {"kind": "transition", "shape_a": "fist", "shape_b": "point"}, "right": {"kind": "hold", "shape_a": "fist"}}},
    ]  # fmt: skip
    requests = [
        _request(0, 0, "fist"), _request(0, 1, "fist"),  # both hands: the same shape
        _request(1, 1, "point"),  # the other hand stays relaxed (and is not a request)
        _request(2, 1, "v_sign"),  # the other hand waves
        _request(3, 0, "point"), _request(3, 1, "fist"),  # different shapes
    ]  # fmt: skip
    got = ["fist", "relaxed", "relaxed", "relaxed", "fist", "fist"]
    labels = np.array([GESTURE_NAMES.index(name) for name in got])
    assert gate.by_other_hand(records, requests, labels) == (
        "hold to another shape 0/1 (0 relaxed); movement 0/1 (1 relaxed); "
        "relaxed 0/1 (1 relaxed); same shape 1/2 (1 relaxed); "
        "transition to another shape 1/1 (0 relaxed)"
    )
    assert gate.same_or_not(labels, requests) == (
        "symmetric 1/2; asymmetric 1/4; misses: relaxed 3, other hand's shape 1, other 0"
    )
    assert gate.by_shape(requests, labels) == (
        "fist 2/3 (misses: relaxed 1); point 0/2 (misses: fist 1, relaxed 1); "
        "v_sign 0/1 (misses: relaxed 1)"
    )


def test_batched_gate_equals_one_pipeline_call_per_clip(tiny_model, tiny_dataset) -> None:
    pipe = Both2HandsPipeline.from_pretrained(tiny_model)
    settings = dict(seed=2, sampler="dpm", num_steps=3)
    from both2hands.motion.demo import demo_motion

    report = gate.run_gate(
        pipe, tiny_dataset, ("test",), max_clips=6, novel_body=demo_motion(60), **settings
    )
    stored = gate.read_split(tiny_dataset, "test")
    records = stored.records[:6]
    clips = [stored.clip(k, str(k)) for k in range(len(records))]
    requests = gate.shape_requests(records, clips)
    assert report.splits["test"].requests == len(requests) > 0
    # The same figures from one pipeline call per clip (what the gate did before it batched).
    poses = {
        r.clip: pipe(text=clips[r.clip].texts["hand"][0], body=clips[r.clip], **settings)
        .hand_pose[0]
        .reshape(-1, 30, 3)
        for r in requests
    }
    hands = [poses.get(k, np.zeros((c.num_frames, 30, 3))) for k, c in enumerate(clips)]
    labels = gate.requested_shape_labels(hands, requests)
    expected = float(np.mean(labels == [r.shape for r in requests]))
    assert report.splits["test"].accuracy == expected
    assert report.splits["test"].by_shape == gate.by_shape(requests, labels)
    assert len(report.novel) == len(gate.NOVEL_PROMPTS)
    text = gate.format_gate(report)
    assert f"test: gesture_accuracy={expected:.3f} over {len(requests)} hand requests" in text
    assert text.endswith(f"novel prompts: {report.novel_hits}/{len(gate.NOVEL_PROMPTS)}")


def test_text_branch_alone_is_the_same_on_any_body(tiny_model) -> None:
    # The text denoiser never sees the body: its hands, projected onto two different bodies and
    # read back as local rotations, are the same.
    from both2hands.motion.demo import demo_motion
    from both2hands.pipeline import neutral_body

    pipe = Both2HandsPipeline.from_pretrained(tiny_model)
    kwargs = dict(text="make a fist", seed=1, sampler="ddim", num_steps=2, body_branch=None)
    on_demo = pipe(body=demo_motion(40), **kwargs).hand_pose
    on_rest = pipe(body=neutral_body(40), **kwargs).hand_pose
    np.testing.assert_allclose(on_demo, on_rest, atol=1e-4)
    with pytest.raises(ValueError, match="give a text"):
        pipe(body=demo_motion(40), body_branch=None)


def test_cli_gate_prints_and_writes_its_figures(tiny_model, tiny_dataset, tmp_path, capsys):
    import json

    from both2hands import cli

    out = tmp_path / "gate.json"
    cli.main(
        ["evaluate", "--gate", "--checkpoint", str(tiny_model), "--data", str(tiny_dataset)]
        + ["--split", "test", "--max-clips", "3", "--num-steps", "2", "--out", str(out)]
    )
    printed = capsys.readouterr().out
    figures = json.loads(out.read_text())
    accuracy = figures["splits"]["test"]["accuracy"]
    assert f"test: gesture_accuracy={accuracy:.3f}" in printed
    assert "test_heldout_phrasing" not in figures["splits"]
    assert figures["novel_hits"] == sum(p["got"] == p["wanted"] for p in figures["novel_prompts"])
