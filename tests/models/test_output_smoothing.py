"""The denoiser's temporal output layer: a binomial start that cancels alternation, padding safe."""

import pytest
import torch
from einops import rearrange

from both2hands.models import DenoiserConfig, HandDenoiser
from both2hands.models.denoiser import _binomial_smoother

TINY = dict(latent_dim=16, num_layers=1, num_heads=2, ff_dim=16, dropout=0.0)


def test_binomial_start_cancels_an_alternation_and_keeps_a_line():
    conv = _binomial_smoother(2, 3)
    torch.testing.assert_close(conv.weight[0, 0], torch.tensor([0.25, 0.5, 0.25]))
    alternation = torch.tensor([1.0, -1.0] * 4).expand(1, 2, 8)
    assert conv(alternation).abs().max() == 0.0
    line = torch.arange(8.0).expand(1, 2, 8)
    torch.testing.assert_close(conv(line), line[..., 1:-1])  # a straight line passes unchanged
    assert [float(w) for w in _binomial_smoother(1, 5).weight.detach()[0, 0] * 16] == [
        1,
        4,
        6,
        4,
        1,
    ]


def test_smoothed_denoiser_output_ignores_what_padding_holds():
    torch.manual_seed(0)
    model = HandDenoiser(
        DenoiserConfig(text_dim=8, hand_tokens=True, frames_per_token=2, output_smoothing=3, **TINY)
    ).eval()
    hands = torch.randn(1, 10, 30, 9)
    text = torch.randn(1, 8)
    padding = torch.zeros(1, 10, dtype=torch.bool)
    padding[:, 7:] = True
    steps = torch.tensor([10])
    a = model(hands, steps, text=text, padding_mask=padding)
    other = hands.clone()
    other[:, 7:] = 5.0  # different padding content
    b = model(other, steps, text=text, padding_mask=padding)
    torch.testing.assert_close(a[:, :7], b[:, :7])
    with pytest.raises(ValueError, match="output_smoothing must be 0 or an odd kernel size"):
        DenoiserConfig(output_smoothing=2)


@pytest.mark.parametrize("real_frames", [10, 7, 2, 1])
def test_an_alternation_is_cancelled_at_the_ends_too(real_frames):
    """Frame-to-frame alternation around a mean comes out as the mean on every real frame,
    the first and the last included (repeating the end frame let half of it through there)."""
    model = HandDenoiser(
        DenoiserConfig(text_dim=8, hand_tokens=True, frames_per_token=2, output_smoothing=3, **TINY)
    ).eval()
    mean = torch.randn(1, 1, 30, 9)
    sign = torch.tensor([1.0, -1.0] * 5)[None, :, None, None]
    output = mean + 0.7 * sign  # (1, 10, 30, 9)
    padding = torch.arange(10)[None] >= real_frames
    with torch.no_grad():
        smoothed = model._smooth(output, padding if real_frames < 10 else None)
    if real_frames == 1:  # nothing to cancel against: the one frame stays
        torch.testing.assert_close(smoothed[:, :1], output[:, :1])
    else:
        torch.testing.assert_close(smoothed[:, :real_frames], mean.expand(1, real_frames, 30, 9))


@pytest.mark.parametrize("kernel", [3, 5])
def test_the_layer_is_its_convolution_on_the_mirrored_sequence(kernel):
    """``_smooth`` gives what its ``Conv1d`` gives on the sequence mirrored about its first and
    its last real frame, written out by hand here: values and gradients, trained-like weights."""
    torch.manual_seed(kernel)
    model = HandDenoiser(
        DenoiserConfig(
            text_dim=8, hand_tokens=True, frames_per_token=2, output_smoothing=kernel, **TINY
        )
    )
    with torch.no_grad():  # trained weights differ per channel and are not symmetric
        model.output_smoothing.weight.normal_()
    output = torch.randn(2, 11, 30, 9)
    padding = torch.arange(11)[None] >= torch.tensor([[11], [6]])
    smoothed = model._smooth(output, padding)
    half = kernel // 2
    references = []
    for row, real in enumerate((11, 6)):
        # the mirrored extension written out by hand: ..., x2, x1, [x0 ... x_last], x_last-1, ...
        frames = list(range(half, 0, -1)) + list(range(real)) + [real - 2 - k for k in range(half)]
        frames += [0] * (11 - real)  # padding rows read past the sequence; only real ones compared
        extended = output[row, [min(max(f, 0), real - 1) for f in frames]]
        conv = model.output_smoothing(rearrange(extended, "t j f -> 1 (j f) t"))
        references.append(rearrange(conv, "1 (j f) t -> t j f", j=30)[:real])
    torch.testing.assert_close(smoothed[0], references[0])
    torch.testing.assert_close(smoothed[1, :6], references[1])
    (grad,) = torch.autograd.grad(smoothed[0].sum(), model.output_smoothing.weight)
    (expected,) = torch.autograd.grad(references[0].sum(), model.output_smoothing.weight)
    torch.testing.assert_close(grad, expected)
