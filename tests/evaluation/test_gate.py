"""The gesture gate: its rule on hand-made sequences and motions, its breakdowns on hand-made
requests and labels; the real row passes it and the template rows fail it; a batched run at tiny
size equals per-request pipeline calls; the script and the CLI entry print it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from both2hands import Both2HandsPipeline
from both2hands.evaluation import GESTURE_NAMES, gate
from both2hands.evaluation.references import (
    restyled_hands,
    snapped_hands,
    static_template_hands,
)
from both2hands.evaluation.shape_requests import ShapeRequest
from both2hands.motion.demo import demo_motion


def _request(clip: int, hand: int, shape: str) -> ShapeRequest:
    return ShapeRequest(clip, hand, GESTURE_NAMES.index(shape), np.ones(3, dtype=bool))


def _split(data, split: str = "test", count: int | None = None):
    stored = gate.read_split(data, split)
    records = stored.records[:count]
    return records, [stored.clip(k, str(k)) for k in range(len(records))]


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


def test_held_sequence_keeps_order_and_count_and_drops_flicker() -> None:
    labels = [-1, 2, 2, 2, 2, 5, 2, -1, 3, 3, 3, 3, 2, 2, 2, 2]
    assert gate.held_sequence(labels) == (2, 5, 2, 3, 2)
    # Without the 5 and the unlabelled frames: 2 for five frames, 3 for four, 2 for four.
    assert gate.held_sequence(labels, wanted=(2, 3), min_run=4) == (2, 3, 2)
    assert gate.held_sequence(labels, wanted=(2, 3), min_run=5) == (2,)
    assert gate.held_sequence([-1, -1]) == ()


def test_a_hand_that_jumps_or_holds_still_does_not_move_like_a_hand() -> None:
    relaxed = GESTURE_NAMES.index("relaxed")
    request = gate.GestureRequest(
        clip=0, hand=0, program="wiggle", sequence=(relaxed,), target=None,
        real_jerk=1.0, real_peak_speed=5.0,
    )  # fmt: skip
    still = np.zeros((10, 30, 3))
    score = gate.score_request(still, request)
    assert score.jerk_ratio == pytest.approx(gate.JERK_FLOOR / 1.0)
    assert score.peak_speed_ratio == pytest.approx(gate.PEAK_SPEED_FLOOR / 5.0)
    assert score.too_still and not score.jumps and not score.met
    jumping = still.copy()
    jumping[5:, 0, 0] = np.pi / 2  # one left-hand joint turns 90° between frames 4 and 5
    score = gate.score_request(jumping, request)
    # Two accelerations of 90° over 8 frames x 15 joints: 1.5°/frame², within bounds; the turn
    # itself, 90° in one frame, is 18 times the real peak speed.
    assert score.jerk_ratio == pytest.approx(1.5)
    assert score.peak_speed_ratio == pytest.approx(18.0)
    assert not score.too_still and not score.too_jerky and score.jumps and not score.met
    assert score.shape_made is None and score.shape_label is None


def test_real_row_passes_the_gate_and_template_rows_fail_it(tiny_dataset) -> None:
    records, clips = _split(tiny_dataset)
    requests = gate.gesture_requests(records, clips)
    kinds = {request.program for request in requests}
    assert {"hold", "transition"} <= kinds and len(kinds) >= 4  # movements are requests too
    rows = {
        row: gate.GateRow.of(gate.score_requests(hands, requests))
        for row, hands in {
            "real": [clip.hand_pose for clip in clips],
            "restyled": restyled_hands(records, clips[0].fps),
            "static_template": static_template_hands(records, clips),
            "snapped": snapped_hands(clips),
        }.items()
    }
    assert rows["real"].gesture_accuracy >= 0.95
    assert rows["real"].median_jerk_ratio == 1.0  # the ground truth against itself
    for row in ("static_template", "snapped"):
        assert rows[row].shape_only == 1.0  # the shape-only rule is fooled ...
        assert rows[row].gesture_accuracy <= 0.3  # ... the gate is not
    assert rows["static_template"].too_still == len(requests)
    assert rows["snapped"].jumps > len(requests) / 2
    # Another style of the same programs: every shape and sequence, but not always the jerk.
    restyled = rows["restyled"]
    assert restyled.shape_only == 1.0 and restyled.sequence_matched >= 0.95
    assert restyled.jumps == 0 and restyled.too_still + restyled.too_jerky > 0
    assert 0.5 <= restyled.gesture_accuracy < rows["real"].gesture_accuracy


def test_chance_levels_are_the_commonest_answer() -> None:
    def request(sequence: tuple[int, ...], target: int | None) -> gate.GestureRequest:
        shape = None if target is None else ShapeRequest(0, 0, target, np.ones(2, dtype=bool))
        return gate.GestureRequest(0, 0, "hold", sequence, shape, 1.0, 1.0)

    requests = [request((1, 2), 2), request((3, 2), 2), request((1, 2), 2), request((4,), None)]
    assert gate.chance_levels(requests) == {"gesture_accuracy": 0.5, "shape_only": 1.0}


def test_wrong_text_is_a_derangement(tiny_dataset) -> None:
    assert gate.derangement(["a", "b", "c"]) == [1, 2, 0]
    assert gate.derangement(["a", "a", "b", "b"]) == [2, 3, 0, 1]  # a shift of 1 keeps a text
    with pytest.raises(ValueError, match="at least 2 clips"):
        gate.derangement(["a"])
    _, clips = _split(tiny_dataset)
    texts = [clip.texts["hand"][0] for clip in clips]
    source = gate.derangement(texts)
    assert sorted(source) == list(range(len(texts)))
    assert all(texts[s] != texts[k] for k, s in enumerate(source))


def test_batched_gate_equals_one_pipeline_call_per_clip(tiny_model, tiny_dataset) -> None:
    pipe = Both2HandsPipeline.from_pretrained(tiny_model)
    settings = dict(seed=2, sampler="dpm", num_steps=3)
    report = gate.run_gate(
        pipe, tiny_dataset, ("test",), max_clips=6, novel_body=demo_motion(60), **settings
    )
    records, clips = _split(tiny_dataset, count=6)
    requests = gate.gesture_requests(records, clips)
    split = report.splits["test"]
    assert split.requests == len(requests) > 0
    assert set(split.rows) == set(gate.GATE_ROWS)
    # The same figures from one pipeline call per clip (what the gate did before it batched).
    texts = [clip.texts["hand"][0] for clip in clips]
    wrong = gate.derangement(texts)
    own, other = {}, {}
    for k in {r.clip for r in requests}:
        own[k] = pipe(text=texts[k], body=clips[k], **settings).hand_pose[0].reshape(-1, 30, 3)
        other[k] = pipe(text=texts[wrong[k]], body=clips[k], **settings).hand_pose[0]
    expected = gate.GateRow.of(gate.score_requests(own, requests))
    wrong_text = gate.GateRow.of(
        gate.score_requests({k: v.reshape(-1, 30, 3) for k, v in other.items()}, requests)
    )
    for row, figures in (("generated", expected), ("wrong_text", wrong_text)):
        assert split.rows[row].gesture_accuracy == figures.gesture_accuracy
        assert split.rows[row].shape_only == figures.shape_only
        assert split.rows[row].median_jerk_ratio == pytest.approx(figures.median_jerk_ratio)
    assert split.rows["real"].gesture_accuracy >= 0.95
    assert len(split.details) == len(requests)
    assert len(report.novel) == len(gate.NOVEL_PROMPTS)
    text = gate.format_gate(report)
    assert (
        f"test: gesture_accuracy={expected.gesture_accuracy:.3f} (wrong text "
        f"{wrong_text.gesture_accuracy:.3f}, chance {split.chance['gesture_accuracy']:.3f}, "
        f"restyled {split.rows['restyled'].gesture_accuracy:.3f}) "
        f"over {len(requests)} hand requests; shape_only={expected.shape_only:.3f}"
    ) in text
    assert text.endswith(f"novel prompts: {report.novel_hits}/{len(gate.NOVEL_PROMPTS)}")


def test_text_branch_alone_is_the_same_on_any_body(tiny_model) -> None:
    # The text denoiser never sees the body: its hands, projected onto two different bodies and
    # read back as local rotations, are the same.
    from both2hands.pipeline import neutral_body

    pipe = Both2HandsPipeline.from_pretrained(tiny_model)
    kwargs = dict(text="make a fist", seed=1, sampler="ddim", num_steps=2, body_branch=None)
    on_demo = pipe(body=demo_motion(40), **kwargs).hand_pose
    on_rest = pipe(body=neutral_body(40), **kwargs).hand_pose
    np.testing.assert_allclose(on_demo, on_rest, atol=1e-4)
    with pytest.raises(ValueError, match="give a text"):
        pipe(body=demo_motion(40), body_branch=None)


def test_cli_gate_prints_and_writes_its_figures(tiny_model, tiny_dataset, tmp_path, capsys):
    from both2hands import cli

    out = tmp_path / "gate.json"
    assert (
        cli.main(
            ["evaluate", "--gate", "--checkpoint", str(tiny_model), "--data", str(tiny_dataset)]
            + ["--split", "test", "--max-clips", "3", "--num-steps", "2", "--out", str(out)]
        )
        == 0
    )
    printed = capsys.readouterr().out
    figures = json.loads(out.read_text())
    split = figures["splits"]["test"]
    accuracy = split["rows"]["generated"]["gesture_accuracy"]
    assert f"test: gesture_accuracy={accuracy:.3f} (wrong text" in printed
    restyled = split["rows"]["restyled"]["gesture_accuracy"]
    assert f", restyled {restyled:.3f}) over {split['requests']} hand requests" in printed
    assert set(split["rows"]) == set(gate.GATE_ROWS)
    assert set(split["chance"]) == {"gesture_accuracy", "shape_only"}
    assert len(split["details"]) == split["requests"]
    assert set(split["details"][0]["rows"]) == set(gate.GATE_ROWS)
    assert figures["rule"]["jerk_bounds"] == list(gate.JERK_BOUNDS)
    assert "test_heldout_phrasing" not in figures["splits"]
    assert figures["novel_hits"] == sum(p["got"] == p["wanted"] for p in figures["novel_prompts"])


def test_cli_evaluate_needs_data_unless_real(capsys) -> None:
    from both2hands import cli

    assert cli.main(["evaluate", "--gate"]) == 2
    assert "--data" in capsys.readouterr().err


def test_check_gestures_script_prints_and_writes_the_gate(
    load_script, tiny_model, tiny_dataset, tmp_path, capsys
):
    import json

    out = tmp_path / "gate.json"
    status = load_script("check_gestures").main(
        ["--checkpoint", str(tiny_model), "--data", str(tiny_dataset), "--max-clips", "3"]
        + ["--num-steps", "2", "--out", str(out)]
    )
    assert status == 0
    printed = capsys.readouterr().out
    figures = json.loads(out.read_text())
    assert set(figures["splits"]) == {"test", "test_heldout_phrasing"}
    assert printed.rstrip().endswith(f"novel prompts: {figures['novel_hits']}/6")
