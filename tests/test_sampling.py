import pytest
import torch

from both2hands.diffusion import MotionDiffusion
from both2hands.models import BlenderConfig, CrossAttentionBlender, DenoiserConfig, HandDenoiser
from both2hands.sampling import blend, sample_branches

TINY = dict(latent_dim=32, num_layers=1, num_heads=2, ff_dim=32)
SHAPE = (2, 6, 30, 9)


@pytest.fixture(scope="module")
def models():
    torch.manual_seed(0)
    body = HandDenoiser(DenoiserConfig(body_joints=22, **TINY)).eval()
    text = HandDenoiser(DenoiserConfig(text_dim=8, **TINY)).eval()
    torch.nn.init.normal_(text.null_text)
    return body, text


def _conditions():
    generator = torch.Generator().manual_seed(3)
    return torch.randn(2, 6, 22, 9, generator=generator), torch.randn(2, 8, generator=generator)


def _both_branches(models, **extra):
    """Return ``sample_branches`` keyword arguments for both tiny branches, DDIM 4 steps."""
    body_model, text_model = models
    body, text = _conditions()
    return dict(
        body_denoiser=body_model,
        body=body,
        text_denoiser=text_model,
        text=text,
        sampler="ddim",
        num_steps=4,
        **extra,
    )


def test_both_branches_sampled_with_seeded_determinism(models):
    kwargs = _both_branches(models)
    first = sample_branches(
        MotionDiffusion(), SHAPE, generator=torch.Generator().manual_seed(1), **kwargs
    )
    second = sample_branches(
        MotionDiffusion(), SHAPE, generator=torch.Generator().manual_seed(1), **kwargs
    )
    assert first.hands_body.shape == SHAPE and first.hands_local.shape == SHAPE
    torch.testing.assert_close(first.hands_body, second.hands_body, atol=0, rtol=0)
    torch.testing.assert_close(first.hands_local, second.hands_local, atol=0, rtol=0)
    other = sample_branches(
        MotionDiffusion(), SHAPE, generator=torch.Generator().manual_seed(2), **kwargs
    )
    assert not torch.allclose(first.hands_body, other.hands_body)


def test_final_sample_is_the_last_x0_prediction_for_ddim(models):
    body_model, _ = models
    body, _ = _conditions()
    calls = []
    original_forward = body_model.forward

    def recording_forward(*args, **kwargs):
        calls.append(original_forward(*args, **kwargs))
        return calls[-1]

    body_model.forward = recording_forward
    try:
        result = sample_branches(
            MotionDiffusion(),
            SHAPE,
            body_denoiser=body_model,
            body=body,
            sampler="ddim",
            num_steps=3,
        )
    finally:
        del body_model.forward
    assert len(calls) == 3 and result.hands_local is None
    torch.testing.assert_close(result.hands_body, calls[-1], atol=1e-5, rtol=0)


def test_guidance_scales(models):
    _, text_model = models
    _, text = _conditions()

    def run(guidance, text_embedding=text):
        return sample_branches(
            MotionDiffusion(),
            SHAPE,
            text_denoiser=text_model,
            text=text_embedding,
            sampler="ddim",
            num_steps=3,
            guidance=guidance,
            generator=torch.Generator().manual_seed(0),
        ).hands_local

    plain = run(1.0)
    # Guidance 0 keeps only the unconditional prediction: the same as feeding the null embedding.
    torch.testing.assert_close(
        run(0.0), run(1.0, text_model.null_text.detach().expand(2, 8)), atol=1e-5, rtol=0
    )
    assert not torch.allclose(run(2.5), plain)


def test_blend_passes_feed_back_output():
    torch.manual_seed(0)
    blender = CrossAttentionBlender(
        BlenderConfig(latent_dim=32, num_layers=2, num_heads=2, ff_dim=32)
    ).eval()
    hands_body, hands_text = torch.randn(SHAPE), torch.randn(SHAPE)
    once = blender(hands_body, hands_text)
    torch.testing.assert_close(blend(blender, hands_body, hands_text, passes=1), once)
    torch.testing.assert_close(
        blend(blender, hands_body, hands_text, passes=2), blender(once, hands_text)
    )
    with pytest.raises(ValueError, match="passes"):
        blend(blender, hands_body, hands_text, passes=0)


def test_needs_a_branch():
    with pytest.raises(ValueError, match="needs"):
        sample_branches(MotionDiffusion(), SHAPE)


def test_bfloat16_precision_is_close_to_float32_and_checked(models):
    kwargs = _both_branches(models, guidance=2.0)

    def run(precision):
        return sample_branches(
            MotionDiffusion(),
            SHAPE,
            generator=torch.Generator().manual_seed(1),
            precision=precision,
            **kwargs,
        )

    full, half = run("float32"), run("bfloat16")
    for a, b in ((full.hands_body, half.hands_body), (full.hands_local, half.hands_local)):
        # float32 out, bfloat16 rounding inside (8 mantissa bits: ~0.4 % per product).
        assert b.dtype == torch.float32
        assert 0 < (a - b).abs().max() < 0.1 * a.abs().max()
    with pytest.raises(ValueError, match="precision"):
        run("float16")
