"""The real-motion report: its figures against hand-computed values on the real BOTH57M example,
a tiny model's run on the real AMASS sample (body only, 120 fps), and the CLI entry."""

from __future__ import annotations

import json

import numpy as np
import pytest

from both2hands import Both2HandsPipeline
from both2hands.evaluation import real
from both2hands.motion import save_amass
from both2hands.motion.demo import demo_motion


@pytest.fixture(scope="module")
def example_clips(both57m_example_path):
    return real.load_real_clips([both57m_example_path])


def test_own_real_hands_score_as_the_real_hands(example_clips) -> None:
    report = real.real_motion_figures(example_clips, [c.hand_pose for c in example_clips])
    assert len(report.clips) == len(example_clips) == 10
    for clip, figures in zip(example_clips, report.clips, strict=True):
        own = figures.rows["generated"]
        assert own.jerk_ratio == pytest.approx(1.0)
        assert own.mpjre_deg == pytest.approx(0.0, abs=1e-5)
        assert own.l2 == pytest.approx(0.0, abs=1e-9)
        assert own.out_of_range == 0.0
        assert own.max_angle_deg == pytest.approx(figures.real_max_angle_deg)
        assert figures.frames == clip.num_frames and figures.text is None
    assert report.overall.rows["generated"].jerk_ratio == pytest.approx(1.0)


def test_flat_hand_mpjre_is_the_mean_rotation_angle_of_the_real_hands(example_clips) -> None:
    report = real.real_motion_figures(example_clips, [c.hand_pose for c in example_clips])
    for clip, figures in zip(example_clips, report.clips, strict=True):
        angles = np.degrees(np.linalg.norm(clip.hand_pose, axis=-1))  # (frames, 30)
        assert figures.rows["flat_hand"].mpjre_deg == pytest.approx(angles.mean(), rel=1e-9)
        assert figures.rows["flat_hand"].max_angle_deg == 0.0
        assert figures.rows["flat_hand"].jerk_ratio == 0.0
    pooled = np.degrees(
        np.linalg.norm(np.concatenate([c.hand_pose for c in example_clips]), axis=-1)
    )
    assert report.overall.rows["flat_hand"].mpjre_deg == pytest.approx(pooled.mean(), rel=1e-9)
    # The real data's own mean pose is closer to it than the flat hand.
    assert report.overall.rows["mean_pose"].mpjre_deg < report.overall.rows["flat_hand"].mpjre_deg


def test_out_of_range_counts_joint_frames_beyond_the_real_range_and_margin(example_clips) -> None:
    hands = [c.hand_pose.copy() for c in example_clips]
    joint_max = np.concatenate(hands).max(axis=0)  # (30, 3) radians
    hands[0][3, 7, 1] = joint_max[7, 1] + np.radians(9.0)  # inside the 10° margin
    hands[0][4, 7, 1] = joint_max[7, 1] + np.radians(11.0)  # outside it
    report = real.real_motion_figures(example_clips, hands, margin_deg=10.0)
    assert report.clips[0].rows["generated"].out_of_range == pytest.approx(
        1 / (example_clips[0].num_frames * 30)
    )
    assert report.clips[1].rows["generated"].out_of_range == 0.0


@pytest.mark.filterwarnings("ignore:.*the body is Y-up")  # the demo motion is Y-up
def test_a_clip_without_hands_is_refused(tmp_path) -> None:
    path = tmp_path / "no_hands.npz"
    motion = demo_motion(30)
    save_amass(path, motion.with_hands(np.zeros_like(motion.hand_pose)))
    with pytest.raises(ValueError, match="all zero"):
        real.load_real_clips([path])


def test_amass_sample_is_generated_from_its_body(tiny_model, amass_sample_path) -> None:
    pipe = Both2HandsPipeline.from_pretrained(tiny_model)
    report = real.real_motion_report(pipe, [amass_sample_path], num_steps=2)
    (clip,) = report.clips
    assert (clip.frames, clip.fps, clip.text) == (601, 120.0, None)
    assert report.jerk_fps == 30.0
    for row in real.REAL_ROWS:
        assert np.isfinite(list(vars(clip.rows[row]).values())).all()
    assert report.settings["seed"] == 0
    assert "amass_sample.npz" in real.format_real_report(report)


def test_cli_real_prints_and_writes_the_report(
    tiny_model, both57m_example_path, tmp_path, capsys
) -> None:
    from both2hands import cli

    out = tmp_path / "real.json"
    spec = f"{both57m_example_path}#2"
    argv = ["evaluate", "--real", spec, "--checkpoint", str(tiny_model), "--num-steps", "2"]
    assert cli.main([*argv, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    figures = json.loads(out.read_text())
    (clip,) = figures["clips"]
    assert clip["source"].endswith("#2") and clip["text"]  # generated with its first hand text
    assert set(clip["rows"]) == set(real.REAL_ROWS) == set(figures["overall"]["rows"])
    assert "ExampleDataset.p#2" in printed and "overall" in printed
    assert cli.main([*argv, "--data", str(tmp_path)]) == 2
    assert "drop --gate and --data" in capsys.readouterr().err


def test_seeds_summary_of_hand_computed_reports(example_clips) -> None:
    # The clips' own hands have the real jerk (ratio 1), the flat hand none (ratio 0).
    own = real.real_motion_figures(example_clips, [c.hand_pose for c in example_clips])
    flat = real.real_motion_figures(
        example_clips, [np.zeros_like(c.hand_pose) for c in example_clips]
    )
    own.settings, flat.settings = {"seed": 0}, {"seed": 1}
    summary = real.RealSeedsSummary.from_reports([own, flat])
    assert summary.seeds == [0, 1]
    assert summary.jerk_ratio == pytest.approx([1.0, 0.0])
    assert summary.jerk_ratio_mean == pytest.approx(0.5)
    # t(1) = 12.706; the spread of (1, 0) is √½, over √2 values: 12.706 / 2.
    assert summary.jerk_ratio_ci95 == pytest.approx(12.7062 / 2, rel=1e-4)
    assert summary.max_angle_deg_max == pytest.approx(own.overall.real_max_angle_deg)
    assert summary.out_of_range == [0.0, flat.overall.rows["generated"].out_of_range]
    assert "over 2 seeds: jerk× 0.50 ± 6.35" in real.format_real_seeds(summary)
    with pytest.raises(ValueError, match="at least one"):
        real.RealSeedsSummary.from_reports([])


def test_seeds_are_reports_with_each_seed(tiny_model, both57m_example_path) -> None:
    pipe = Both2HandsPipeline.from_pretrained(tiny_model)
    paths = [f"{both57m_example_path}#2"]
    reports, summary = real.real_motion_seeds(pipe, paths, [0, 3], num_steps=2)
    alone = real.real_motion_report(pipe, paths, seed=3, num_steps=2)
    assert [r.settings["seed"] for r in reports] == summary.seeds == [0, 3]
    assert reports[1].overall.rows == alone.overall.rows
    assert summary.jerk_ratio[1] == alone.overall.rows["generated"].jerk_ratio
    assert summary.jerk_ratio[0] != summary.jerk_ratio[1]  # another seed, other hands


def test_cli_real_seeds_adds_the_summary(
    tiny_model, both57m_example_path, tmp_path, capsys
) -> None:
    from both2hands import cli

    out = tmp_path / "real.json"
    argv = ["evaluate", "--checkpoint", str(tiny_model), "--num-steps", "2"]
    spec = f"{both57m_example_path}#2"
    assert cli.main([*argv, "--real", spec, "--real-seeds", "2", "--out", str(out)]) == 0
    assert "over 2 seeds" in capsys.readouterr().out
    figures = json.loads(out.read_text())
    assert figures["seeds"]["seeds"] == [0, 1] and figures["settings"]["seed"] == 0
    assert (
        figures["seeds"]["jerk_ratio"][0] == figures["overall"]["rows"]["generated"]["jerk_ratio"]
    )
    assert cli.main([*argv, "--real", spec, "--real-seeds", "0"]) == 2
    assert "--real-seeds must be at least 1" in capsys.readouterr().err
    assert cli.main([*argv, "--data", str(tmp_path), "--real-seeds", "2"]) == 2
    assert "--real-seeds is --real's" in capsys.readouterr().err
