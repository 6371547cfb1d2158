"""The text denoiser's auxiliary summary loss (``summary_head``, ``stage1.summary_loss``) and the
stage-1 reconstruction norm (``stage1.reconstruction_norm``)."""

import pytest
import torch

from both2hands.diffusion import DiffusionConfig, MotionDiffusion
from both2hands.models import DenoiserConfig, HandDenoiser
from both2hands.text import TinyClipTextEncoder
from both2hands.training.config import Stage1Config
from both2hands.training.data import FeatureBatch
from both2hands.training.objectives import NoiseDraw, Stage1Objective, _denoise_both, summary_l1

ENCODER = TinyClipTextEncoder()
TEXTS = ["make a fist with the left hand", "wave with the right hand", "clap"]


def _batch(frames: int = 6) -> FeatureBatch:
    hands = torch.randn(3, frames, 30, 9)
    padding = torch.zeros(3, frames, dtype=torch.bool)
    padding[1, 4:] = True  # the second window has 4 real frames
    return FeatureBatch(
        body=torch.zeros(3, frames, 22, 9),
        hands_global=hands.clone(),
        hands_local=hands,
        padding=padding,
        text_index=torch.arange(3),
    )


def test_summary_loss_is_the_l1_to_each_windows_mean_hands_over_real_frames(reader_denoiser):
    denoiser = reader_denoiser(summary_head=True)
    with torch.no_grad():  # a constant prediction: the head's bias
        denoiser.summary_head.weight.zero_()
        denoiser.summary_head.bias.copy_(torch.linspace(-1, 1, 15 * 9))
    batch, text = _batch(), denoiser.encode_text(ENCODER, TEXTS)
    drop = torch.tensor([False, False, True])  # a dropped text does not count
    prediction = torch.linspace(-1, 1, 15 * 9).reshape(15, 9)
    expected = []
    for row, frames in ((0, 6), (1, 4)):
        mean = batch.hands_local[row, :frames].mean(0)  # (30, 9)
        expected.append((torch.cat((prediction, prediction)) - mean).abs().mean())
    loss = summary_l1(denoiser, batch, text, drop)
    torch.testing.assert_close(loss, torch.stack(expected).mean(), atol=1e-6, rtol=1e-6)
    # Nothing to score when every text is dropped.
    assert summary_l1(denoiser, batch, text, torch.ones(3, dtype=torch.bool)) == 0


def test_summary_loss_trains_the_hand_reader_and_reads_each_hand_from_its_code(reader_denoiser):
    denoiser = reader_denoiser(summary_head=True).train()
    batch, text = _batch(), denoiser.encode_text(ENCODER, TEXTS)
    summary_l1(denoiser, batch, text, torch.zeros(3, dtype=torch.bool)).backward()
    assert all(
        p.grad is not None and p.grad.abs().sum() > 0
        for p in denoiser.hand_reader.parameters()
        if p.dim() > 1
    )
    assert denoiser.transformer.layers[0].linear1.weight.grad is None  # the frames are not involved
    # Equal hand identities give equal codes, so both hands get the same summary.
    with torch.no_grad():
        denoiser.hand_embedding[1] = denoiser.hand_embedding[0]
        summary = denoiser.eval().summarize(text)
    torch.testing.assert_close(summary[:, :, :15], summary[:, :, 15:])


def test_summary_segments_are_the_means_of_equal_spans_of_the_real_frames_in_order(
    reader_denoiser,
):
    denoiser = reader_denoiser(summary_head=True, summary_segments=2)
    bias = torch.linspace(-1, 1, 2 * 15 * 9)  # per hand: span 0's 15 x 9, then span 1's
    with torch.no_grad():
        denoiser.summary_head.weight.zero_()
        denoiser.summary_head.bias.copy_(bias)
    batch, text = _batch(), denoiser.encode_text(ENCODER, TEXTS)
    summary = denoiser.summarize(text)
    assert summary.shape == (3, 2, 30, 9)
    spans = bias.reshape(2, 15, 9)
    torch.testing.assert_close(summary[0, 1, 15:], spans[1])  # the right hand's second span
    prediction = torch.cat((spans, spans), dim=1)  # (2, 30, 9): both hands get the same bias
    expected = []
    # Window 0 has 6 real frames (spans 0-2, 3-5), window 1 has 4 (0-1, 2-3); 2 is dropped.
    for row, cut, frames in ((0, 3, 6), (1, 2, 4)):
        hands = batch.hands_local[row]
        means = torch.stack((hands[:cut].mean(0), hands[cut:frames].mean(0)))
        expected.append((prediction - means).abs().mean())
    loss = summary_l1(denoiser, batch, text, torch.tensor([False, False, True]))
    torch.testing.assert_close(loss, torch.stack(expected).mean(), atol=1e-6, rtol=1e-6)


def test_summary_segments_need_the_summary_head():
    with pytest.raises(ValueError, match="summary_segments must be 1, or more with summary_head"):
        DenoiserConfig(text_dim=16, text_tokens=12, summary_segments=2)
    with pytest.raises(ValueError, match="summary_segments must be 1"):
        DenoiserConfig(text_dim=16, summary_segments=0)


def test_summary_loss_needs_the_hand_reader():
    with pytest.raises(ValueError, match="summary_head reads the per-hand codes"):
        DenoiserConfig(text_dim=16, text_tokens=12, hand_tokens=True, summary_head=True)
    torch.manual_seed(0)
    plain = HandDenoiser(DenoiserConfig(text_dim=16, text_tokens=12, latent_dim=32, num_heads=2))
    with pytest.raises(ValueError, match="no summary head"):
        plain.summarize(plain.encode_text(ENCODER, TEXTS))


def test_stage1_loss_adds_the_weighted_summary_loss(reader_denoiser):
    text_denoiser = reader_denoiser(summary_head=True).train()
    body_denoiser = HandDenoiser(
        DenoiserConfig(body_joints=22, latent_dim=32, num_layers=1, num_heads=2, ff_dim=64)
    )
    diffusion = MotionDiffusion(DiffusionConfig())
    batch, text = _batch(), text_denoiser.encode_text(ENCODER, TEXTS)
    draw = NoiseDraw.draw(batch, diffusion, 0.0, torch.Generator().manual_seed(0))
    torch.manual_seed(1)
    losses = Stage1Objective(body_denoiser, text_denoiser, diffusion, summary_loss=0.5)(
        batch, text, draw
    )
    torch.testing.assert_close(
        losses["loss_summary"], summary_l1(text_denoiser, batch, text, draw.drop_text)
    )
    torch.testing.assert_close(
        losses["loss"],
        losses["loss_body"] + losses["loss_text"] + 0.5 * losses["loss_summary"],
    )
    assert losses["loss_text"] > 0 and losses["loss_summary"] > 0


@pytest.mark.parametrize("norm", ["l1", "l2"])
def test_stage1_reconstruction_norm_is_the_mean_absolute_or_squared_error(reader_denoiser, norm):
    text_denoiser = reader_denoiser(summary_head=True).eval()
    body_denoiser = HandDenoiser(
        DenoiserConfig(body_joints=22, latent_dim=32, num_layers=1, num_heads=2, ff_dim=64)
    ).eval()
    diffusion = MotionDiffusion(DiffusionConfig())
    batch, text = _batch(), text_denoiser.encode_text(ENCODER, TEXTS)
    draw = NoiseDraw.draw(batch, diffusion, 0.0, torch.Generator().manual_seed(0))
    losses = Stage1Objective(body_denoiser, text_denoiser, diffusion, reconstruction_norm=norm)(
        batch, text, draw
    )
    hands_body, hands_local = _denoise_both(
        body_denoiser, text_denoiser, diffusion, batch, text, draw
    )
    real = ~batch.padding
    for name, prediction, target in (
        ("loss_body", hands_body, batch.hands_global),
        ("loss_text", hands_local, batch.hands_local),
    ):
        error = (prediction - target)[real]  # (real frames, 30, 9)
        expected = error.square().mean() if norm == "l2" else error.abs().mean()
        torch.testing.assert_close(losses[name], expected)
    with pytest.raises(ValueError, match="stage1.reconstruction_norm must be one of l1, l2"):
        Stage1Config(reconstruction_norm="huber")
