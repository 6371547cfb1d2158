"""Each hand told when it moves: activity bins (``activity_bins``), the text denoiser's timing
condition and head (``timing_bins``), its loss (``stage1.timing_loss``) and its draw in sampling."""

import math

import numpy as np
import pytest
import torch

from both2hands.diffusion import DiffusionConfig, MotionDiffusion
from both2hands.models import DenoiserConfig, HandDenoiser
from both2hands.models.denoiser import activity_bins
from both2hands.models.layers import sinusoidal_embedding
from both2hands.sampling import sample_branches
from both2hands.text import TinyClipTextEncoder
from both2hands.training.config import ConfigError, load_train_config
from both2hands.training.data import FeatureBatch
from both2hands.training.objectives import (
    NoiseDraw,
    Stage1Objective,
    timing_cross_entropy,
    true_timing,
)

ENCODER = TinyClipTextEncoder()
TEXTS = ["make a fist with the left hand", "wave with the right hand", "clap"]


def _moving_once(frames: int, left_step: int) -> torch.Tensor:
    """Hands ``(1, frames, 30, 9)``: the left hand changes once, between frames ``left_step``
    and ``left_step + 1``; the right hand holds still."""
    hands = torch.zeros(1, frames, 30, 9)
    hands[0, left_step + 1 :, :15] = 1.0
    return hands


def test_a_hand_that_moves_once_is_binned_at_that_time_and_a_still_one_at_the_middle():
    # The change lies at 14.5 of 20 frames: 0.725 of the window, the 8th of 10 bins (index 7).
    bins = activity_bins(_moving_once(20, 14), 10)
    assert bins.tolist() == [[7, 5]]
    # Energy at 2.5 and 12.5, four times as much at the later one: centroid 10.5 / 20 = 0.525.
    hands = torch.zeros(1, 20, 30, 9)
    hands[0, 3:, :15] = 1.0
    hands[0, 13:, :15] = 3.0  # a change of 2: four times the squared change of 1
    assert activity_bins(hands, 10).tolist() == [[5, 5]]
    assert activity_bins(hands, 4).tolist() == [[2, 2]]  # 0.525 of 4 spans: the third


def test_activity_bins_read_only_the_real_frames_of_a_padded_window():
    # The same 20 frames padded to 32 with garbage: the centroid is over the 20 real frames.
    hands = torch.cat((_moving_once(20, 4), torch.randn(1, 12, 30, 9) * 5), dim=1)
    padding = torch.zeros(1, 32, dtype=torch.bool)
    padding[0, 20:] = True
    assert activity_bins(hands, 10, padding).tolist() == [[2, 5]]  # 4.5 / 20 = 0.225


def test_the_told_timing_changes_the_prediction_and_none_is_the_unknown_bin(reader_denoiser):
    denoiser = reader_denoiser(timing_bins=10).eval()
    noisy, steps = torch.randn(3, 8, 30, 9), torch.tensor([500, 500, 500])
    text = denoiser.encode_text(ENCODER, TEXTS)
    early = denoiser(noisy, steps, text=text, timing=torch.zeros(3, 2, dtype=torch.long))
    late = denoiser(noisy, steps, text=text, timing=torch.full((3, 2), 9))
    assert (early - late).abs().max() > 1e-3
    unknown = denoiser(noisy, steps, text=text, timing=torch.full((3, 2), 10))
    torch.testing.assert_close(denoiser(noisy, steps, text=text), unknown)
    with pytest.raises(ValueError, match=r"timing holds one bin per hand: pass shape \(3, 2\)"):
        denoiser(noisy, steps, text=text, timing=torch.zeros(3, dtype=torch.long))


def test_each_token_is_told_its_offset_from_its_hands_centre_time(reader_denoiser):
    # 20 frames in patches of 2, 10 bins: bin b centres on frame 2b + 1, half a frame after the
    # middle of patch b (its frames 2b and 2b + 1), so one bin later is one patch later.
    denoiser = reader_denoiser(timing_bins=10).eval()
    codes = {b: denoiser._timing_codes(torch.tensor([[b, 9 - b]]), 10, None, 1) for b in (3, 4)}
    assert codes[3].shape == (1, 10, 2, 32)
    torch.testing.assert_close(codes[4][:, 1:, 0], codes[3][:, :-1, 0])  # left: one patch later
    torch.testing.assert_close(codes[4][:, :-1, 1], codes[3][:, 1:, 1])  # right: one earlier
    # Patch 3's middle, frame 6.5, lies a quarter patch before bin 3's centre, frame 7.
    quarter = denoiser.timing_projection(sinusoidal_embedding(torch.tensor(-0.25), 32))
    torch.testing.assert_close(codes[3][0, 3, 0], quarter)
    assert (codes[3][0, 3, 0] - codes[3][0, 0, 0]).abs().max() > 1e-3
    # With 12 real frames of 20, bin 4 centres on frame 5.4: patch 2.7 from the window's start.
    padding = torch.zeros(1, 20, dtype=torch.bool)
    padding[0, 12:] = True
    short = denoiser._timing_codes(torch.tensor([[4, 10]]), 10, padding, 1)
    expected = denoiser.timing_projection(sinusoidal_embedding(torch.tensor(0.25 - 2.7), 32))
    torch.testing.assert_close(short[0, 0, 0], expected)
    # Unknown (bin 10): every token of the hand gets the learned unknown vector.
    torch.testing.assert_close(short[0, :, 1], denoiser.unknown_timing.expand(10, -1))


def test_timing_needs_the_hand_reader_and_a_head_to_ask():
    with pytest.raises(ValueError, match="timing_bins is told through the per-hand codes"):
        DenoiserConfig(text_dim=16, text_tokens=12, hand_tokens=True, timing_bins=10)
    torch.manual_seed(0)
    plain = HandDenoiser(DenoiserConfig(text_dim=16, text_tokens=12, latent_dim=32, num_heads=2))
    with pytest.raises(ValueError, match="no timing head"):
        plain.timing_logits(plain.encode_text(ENCODER, TEXTS))


def _batch() -> FeatureBatch:
    hands = torch.cat([_moving_once(10, step) for step in (1, 5, 8)])
    return FeatureBatch(
        body=torch.zeros(3, 10, 22, 9),
        hands_global=hands.clone(),
        hands_local=hands,
        padding=torch.zeros(3, 10, dtype=torch.bool),
        text_index=torch.arange(3),
    )


def test_the_timing_loss_is_the_heads_cross_entropy_to_the_true_bins_of_kept_texts(reader_denoiser):
    denoiser = reader_denoiser(timing_bins=10)
    batch, text = _batch(), denoiser.encode_text(ENCODER, TEXTS)
    assert true_timing(denoiser, batch).tolist() == [[1, 5], [5, 5], [8, 5]]
    with torch.no_grad():  # a head that says bin 5 with logit 2, every other bin 0
        denoiser.timing_head.weight.zero_()
        denoiser.timing_head.bias.zero_()
        denoiser.timing_head.bias[5] = 2.0
    normaliser = math.log(9 + math.exp(2.0))
    hit, miss = normaliser - 2.0, normaliser
    drop = torch.tensor([False, True, False])  # the second text is dropped and does not count
    expected = (miss + hit + miss + hit) / 4  # rows 0 and 2: left missed, right hit
    loss = timing_cross_entropy(denoiser, batch, text, drop)
    assert loss.item() == pytest.approx(expected, rel=1e-6)
    assert timing_cross_entropy(denoiser, batch, text, torch.ones(3, dtype=torch.bool)) == 0


def test_stage1_loss_adds_the_weighted_timing_loss_and_tells_the_denoiser_the_true_bins(
    reader_denoiser,
):
    text_denoiser = reader_denoiser(timing_bins=10).train()
    body_denoiser = HandDenoiser(
        DenoiserConfig(body_joints=22, latent_dim=32, num_layers=1, num_heads=2, ff_dim=64)
    )
    told = []
    text_denoiser.register_forward_pre_hook(
        lambda module, args, kwargs: told.append(kwargs["timing"]), with_kwargs=True
    )
    diffusion = MotionDiffusion(DiffusionConfig())
    batch, text = _batch(), text_denoiser.encode_text(ENCODER, TEXTS)
    draw = NoiseDraw.draw(batch, diffusion, 0.0, torch.Generator().manual_seed(0))
    losses = Stage1Objective(body_denoiser, text_denoiser, diffusion, timing_loss=0.5)(
        batch, text, draw
    )
    assert told[0].tolist() == [[1, 5], [5, 5], [8, 5]]
    torch.testing.assert_close(
        losses["loss"], losses["loss_body"] + losses["loss_text"] + 0.5 * losses["loss_timing"]
    )
    assert losses["loss_timing"] > 0
    with pytest.raises(ValueError, match="timing_loss needs a text denoiser with timing_bins"):
        Stage1Objective(body_denoiser, body_denoiser, diffusion, timing_loss=0.5)


def test_sampling_draws_each_hands_bin_from_the_head_once_and_holds_it(reader_denoiser):
    denoiser = reader_denoiser(timing_bins=10).eval()
    with torch.no_grad():  # a head sure of bin 3 for either hand
        denoiser.timing_head.weight.zero_()
        denoiser.timing_head.bias.zero_()
        denoiser.timing_head.bias[3] = 50.0
    told = []
    denoiser.register_forward_pre_hook(
        lambda module, args, kwargs: told.append(kwargs["timing"]), with_kwargs=True
    )
    text = denoiser.encode_text(ENCODER, TEXTS)
    diffusion = MotionDiffusion(DiffusionConfig())
    sample_branches(
        diffusion, (3, 8, 30, 9), text_denoiser=denoiser, text=text, sampler="ddim", num_steps=4,
        guidance=2.0, generator=torch.Generator().manual_seed(0),
    )  # fmt: skip
    assert len(told) == 4
    for timing in told:  # the guided pair: the text and the null prediction told the same bins
        assert timing.tolist() == [[3, 3]] * 6


def test_a_uniform_head_draws_every_bin_and_the_same_seed_the_same_bins(reader_denoiser):
    denoiser = reader_denoiser(timing_bins=10).eval()
    with torch.no_grad():
        denoiser.timing_head.weight.zero_()
        denoiser.timing_head.bias.zero_()
    text = denoiser.encode_text(ENCODER, TEXTS * 100)
    first = denoiser.sample_timing(text, torch.Generator().manual_seed(4))
    again = denoiser.sample_timing(text, torch.Generator().manual_seed(4))
    assert torch.equal(first, again)
    counts = torch.bincount(first.flatten(), minlength=10)
    assert counts.min() > 30  # 600 draws over 10 equally likely bins: about 60 each


def test_the_timing_loss_weight_and_bins_go_together(tmp_path):
    recipe = tmp_path / "recipe.yaml"
    recipe.write_text("model:\n  text_denoiser: {text_dim: 16}\nstage1: {timing_loss: 1.0}\n")
    with pytest.raises(ConfigError, match="stage1.timing_loss trains the timing head"):
        load_train_config(recipe)


def test_temperature_zero_takes_the_most_likely_bins_and_a_low_one_nearly_so(reader_denoiser):
    logits = torch.tensor([0.0, 1.0, 3.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # bin 2 most likely
    draws = {}
    for temperature in (0.0, 0.2, 1.0):
        denoiser = reader_denoiser(timing_bins=10, timing_temperature=temperature).eval()
        with torch.no_grad():
            denoiser.timing_head.weight.zero_()
            denoiser.timing_head.bias.copy_(logits)
        text = denoiser.encode_text(ENCODER, TEXTS * 100)
        draws[temperature] = denoiser.sample_timing(text, torch.Generator().manual_seed(0))
    assert (draws[0.0] == 2).all()
    # At 0.2 the odds of bin 3 against bin 2 are e^-5: almost every draw is bin 2. At 1, e^-1.
    assert (draws[0.2] == 2).float().mean() > 0.97
    share = (draws[1.0] == 2).float().mean().item()
    expected = math.exp(3) / (7 + math.exp(1) + math.exp(3) + math.exp(2))
    assert abs(share - expected) < 0.06  # 600 draws: a binomial standard error of 0.02
    with pytest.raises(ValueError, match=r"timing_temperature must be a number in \[0, 100\]"):
        DenoiserConfig(timing_temperature=-1.0)


def test_a_call_can_override_the_denoisers_timing_temperature(reader_denoiser):
    denoiser = reader_denoiser(timing_bins=10).eval()  # its own temperature: 1, a draw
    with torch.no_grad():
        denoiser.timing_head.weight.zero_()
        denoiser.timing_head.bias.copy_(torch.tensor([0.0, 0, 0, 0, 0, 0, 0, 1.0, 0, 0]))
    told = []
    denoiser.register_forward_pre_hook(
        lambda module, args, kwargs: told.append(kwargs["timing"]), with_kwargs=True
    )
    text = denoiser.encode_text(ENCODER, TEXTS * 10)
    diffusion = MotionDiffusion(DiffusionConfig())
    settings = {"sampler": "ddim", "num_steps": 2, "generator": torch.Generator().manual_seed(0)}
    sample_branches(
        diffusion, (30, 8, 30, 9), text_denoiser=denoiser, text=text, timing_temperature=0.0,
        **settings,
    )  # fmt: skip
    assert (told[-1] == 7).all()  # the most likely bin for every hand
    sample_branches(diffusion, (30, 8, 30, 9), text_denoiser=denoiser, text=text, **settings)
    assert (told[-1] != 7).any()  # its own draw: bin 7 with probability e / (9 + e), 0.23


def test_the_stage2_timing_temperature_needs_timing_bins(tmp_path):
    recipe = tmp_path / "recipe.yaml"
    recipe.write_text("stage2: {inputs: sampled, timing_temperature: 1.0}\n")
    with pytest.raises(ConfigError, match="stage2.timing_temperature sets the timing draw"):
        load_train_config(recipe)


def test_a_generate_call_chooses_the_timing_draw(timed_pipeline, tiny_model_folder):
    from both2hands.motion.demo import demo_motion
    from both2hands.pipeline import Both2HandsPipeline

    pipe, told = timed_pipeline
    call = dict(text="wave", body=demo_motion(30), num_samples=20, sampler="ddim", num_steps=2)
    own = pipe(**call)  # the model's own setting: 0, each hand's most likely bin
    assert (told[-1] == 7).all() and told[-1].shape == (20, 2)
    drawn = pipe(**call, timing_temperature=1.0)  # bin 7 with probability e / (9 + e), 0.23
    assert (told[-1] != 7).any() and (told[-1] == 7).any()
    assert not np.allclose(own.hand_pose, drawn.hand_pose)
    np.testing.assert_array_equal(pipe(**call, timing_temperature=0.0).hand_pose, own.hand_pose)
    with pytest.raises(ValueError, match=r"timing_temperature must be a number in \[0, 100\]"):
        pipe(**call, timing_temperature=-0.5)
    untimed = Both2HandsPipeline.from_pretrained(tiny_model_folder)
    with pytest.raises(ValueError, match="this model has none"):
        untimed(**call, timing_temperature=1.0)


def test_the_protocol_and_batch_generation_check_the_timing_temperature(tmp_path):
    from both2hands.batch import generate_dataset
    from both2hands.evaluation.protocol import ProtocolConfig

    with pytest.raises(ValueError, match=r"timing_temperature must be a number in \[0, 100\]"):
        ProtocolConfig(timing_temperature=float("nan"))
    with pytest.raises(ValueError, match=r"timing_temperature must be a number in \[0, 100\]"):
        generate_dataset(None, tmp_path, tmp_path / "out", timing_temperature=101.0)
    assert list(tmp_path.iterdir()) == []


def test_a_call_tells_a_hand_when_it_moves_and_the_other_keeps_its_draw(
    timed_pipeline, tiny_model_folder
):
    from both2hands.motion.demo import demo_motion
    from both2hands.pipeline import Both2HandsPipeline

    pipe, told = timed_pipeline
    call = dict(text="wave", body=demo_motion(30), num_samples=20, sampler="ddim", num_steps=2)
    drawn = pipe(**call, timing_temperature=1.0)
    bins = told[-1].clone()
    early = pipe(**call, timing_temperature=1.0, when={"right": 0.25})  # the 3rd tenth: bin 2
    assert (told[-1][:, 1] == 2).all()
    torch.testing.assert_close(told[-1][:, 0], bins[:, 0])  # the left hand's draw is kept
    assert not np.allclose(early.hand_pose, drawn.hand_pose)
    pipe(**call, when=(0.0, 1.0))  # the ends: the first and the last tenth
    assert told[-1].tolist() == [[0, 9]] * 20
    # Told the bins it would draw, the call gives the hands it gives untold.
    own = pipe(**call)  # temperature 0: bin 7 for both
    np.testing.assert_array_equal(pipe(**call, when={"left": 0.75, "right": 0.71}).hand_pose,
                                  own.hand_pose)  # fmt: skip
    for bad, match in (
        ({"middle": 0.5}, "names hands left and right, got 'middle'"),
        ({"left": 1.5}, r"left hand must be a fraction of the clip in \[0, 1\]"),
        ({"right": float("nan")}, r"right hand must be a fraction"),
        ((0.5,), r"a \(left, right\) pair"),
    ):
        with pytest.raises(ValueError, match=match):
            pipe(**call, when=bad)
    with pytest.raises(ValueError, match="tells the text branch when a hand moves: give a text"):
        pipe(body=demo_motion(30), when={"left": 0.5}, sampler="ddim", num_steps=2)
    untimed = Both2HandsPipeline.from_pretrained(tiny_model_folder)
    with pytest.raises(ValueError, match="when .--when. tells a hand's timing"):
        untimed(**call, when={"left": 0.5})


def test_the_when_option_is_parsed_and_checked():
    from both2hands.cli.common import CommandError
    from both2hands.cli.limits import when_option

    assert when_option(None) is None
    assert when_option(["right=0.2"]) == {"right": 0.2}
    assert when_option(["Left=0", "right=1"]) == {"left": 0.0, "right": 1.0}
    for bad, match in (
        (["right"], "expected HAND=FRACTION"),
        (["thumb=0.5"], "expected HAND=FRACTION"),
        (["right=soon"], "expected HAND=FRACTION"),
        (["right=0.2", "right=0.3"], "names the right hand twice"),
        (["left=-0.1"], r"--when left=-0.1: FRACTION must be in \[0, 1\]"),
        (["left=nan"], r"--when left=nan: FRACTION must be in \[0, 1\]"),
    ):
        with pytest.raises(CommandError, match=match):
            when_option(bad)


def test_generate_and_batch_tell_the_when_option(tmp_path, tiny_model_writer):
    from both2hands.batch import file_seed, generate_dataset
    from both2hands.cli import main as both2hands_main
    from both2hands.motion import save_amass
    from both2hands.motion.demo import demo_motion
    from both2hands.pipeline import Both2HandsPipeline

    reader = dict(text_tokens=12, hand_tokens=True, frames_per_token=2, hand_text_layers=1)
    folder = tiny_model_writer(tmp_path / "model", text_denoiser={**reader, "timing_bins": 10})
    body = tmp_path / "bodies" / "body.npz"
    body.parent.mkdir()
    save_amass(body, demo_motion(30))
    out = tmp_path / "o.npz"
    common = ["--text", "wave", "--steps", "2", "--checkpoint", str(folder), "--quiet"]
    assert both2hands_main(["generate", "--body", str(body), "--out", str(out), *common,
                            "--when", "right=0.9"]) == 0  # fmt: skip
    pipe = Both2HandsPipeline.from_pretrained(folder)
    told = pipe(text="wave", body=str(body), num_steps=2, when={"right": 0.9})
    untold = pipe(text="wave", body=str(body), num_steps=2, when={"right": 0.1})
    written = np.load(out)["poses"][:, 66:156]
    np.testing.assert_allclose(written, told.hand_pose[0], atol=1e-5)
    assert not np.allclose(written, untold.hand_pose[0], atol=1e-3)

    batch = tmp_path / "batch"
    assert both2hands_main(["generate", "--body", str(body.parent), "--out", str(batch), *common,
                            "--when", "right=0.9"]) == 0  # fmt: skip
    seed = file_seed(0, "body.npz")
    expected = pipe(text="wave", body=str(body), num_steps=2, seed=seed, when={"right": 0.9})
    np.testing.assert_allclose(
        np.load(batch / "body.npz")["poses"][:, 66:156], expected.hand_pose[0], atol=1e-5
    )
    with pytest.raises(ValueError, match="generated with when=.*resume with the same settings"):
        generate_dataset(pipe, body.parent, batch, text="wave", num_steps=2, when={"right": 0.1})
    with pytest.raises(ValueError, match=r"left hand must be a fraction of the clip"):
        generate_dataset(None, body.parent, tmp_path / "none", when={"left": 2.0})
    assert not (tmp_path / "none").exists()
    # A folder with a file no text covers is refused before any work, naming that file.
    save_amass(body.parent / "other.npz", demo_motion(30))
    with pytest.raises(ValueError, match=r"1 body file\(s\) have no text, e.g. other.npz"):
        generate_dataset(pipe, body.parent, tmp_path / "partly", texts={"body.npz": "wave"},
                         num_steps=2, when={"right": 0.5})  # fmt: skip
    code = both2hands_main(["generate", "--body", str(body.parent), "--out",
                            str(tmp_path / "untexted"), "--steps", "2", "--checkpoint",
                            str(folder), "--quiet", "--when", "left=0.5"])  # fmt: skip
    assert code == 2
    untimed = Both2HandsPipeline.from_pretrained(tiny_model_writer(tmp_path / "untimed"))
    with pytest.raises(ValueError, match="this model has none"):
        generate_dataset(untimed, body.parent, tmp_path / "untimed_out", text="wave",
                         when={"right": 0.5})  # fmt: skip
    for never in ("partly", "untexted", "untimed_out"):
        assert not (tmp_path / never).exists()
