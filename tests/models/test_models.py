import pytest
import torch

from both2hands.checkpoint import ModelConfig
from both2hands.models import BlenderConfig, CrossAttentionBlender, DenoiserConfig, HandDenoiser

TINY = dict(latent_dim=32, num_layers=2, num_heads=4, ff_dim=64)


def _inputs(batch=2, frames=12, seed=0):
    generator = torch.Generator().manual_seed(seed)
    hands = torch.randn(batch, frames, 30, 9, generator=generator)
    body = torch.randn(batch, frames, 22, 9, generator=generator)
    text = torch.randn(batch, 16, generator=generator)
    return hands, body, text


def test_body_denoiser_shapes_and_requires_body():
    model = HandDenoiser(DenoiserConfig(body_joints=22, **TINY)).eval()
    hands, body, _ = _inputs()
    assert model(hands, torch.tensor([1, 999]), body=body).shape == hands.shape
    with pytest.raises(ValueError, match="body-conditioned"):
        model(hands, torch.tensor([1, 2]))


def test_text_denoiser_uses_text_and_null_embedding():
    model = HandDenoiser(DenoiserConfig(text_dim=16, **TINY)).eval()
    torch.nn.init.normal_(model.null_text)
    hands, _, text = _inputs()
    t = torch.tensor([10, 10])
    out = model(hands, t, text=text)
    assert not torch.allclose(out, model(hands, t, text=text + 1.0))
    dropped = model(hands, t, text=text, drop_text=torch.tensor([True, False]))
    # Dropping replaces the text by the learned null for that sample only.
    null_for_all = model(hands, t, text=model.null_text.expand(2, 16))
    torch.testing.assert_close(dropped[0], null_for_all[0])
    torch.testing.assert_close(dropped[1], out[1])
    with pytest.raises(ValueError, match="text-conditioned"):
        model(hands, t)


def test_dropout_off_in_eval_gives_identical_calls():
    model = HandDenoiser(DenoiserConfig(text_dim=16, dropout=0.5, condition_dropout=0.5, **TINY))
    hands, _, text = _inputs()
    t = torch.tensor([5, 6])
    model.train()
    assert not torch.allclose(model(hands, t, text=text), model(hands, t, text=text))
    model.eval()
    torch.testing.assert_close(
        model(hands, t, text=text), model(hands, t, text=text), atol=0, rtol=0
    )


def test_padding_frames_do_not_affect_real_frames():
    model = HandDenoiser(DenoiserConfig(body_joints=22, **TINY)).eval()
    hands, body, _ = _inputs(batch=1, frames=10)
    mask = torch.zeros(1, 10, dtype=torch.bool)
    mask[:, 7:] = True
    out = model(hands, torch.tensor([3]), body=body, padding_mask=mask)
    changed = hands.clone()
    changed[:, 7:] = 100.0
    out_changed = model(changed, torch.tensor([3]), body=body, padding_mask=mask)
    torch.testing.assert_close(out[:, :7], out_changed[:, :7], atol=1e-5, rtol=0)


def test_blender_alternates_key_value_source_every_layer():
    model = CrossAttentionBlender(
        BlenderConfig(latent_dim=32, num_layers=4, num_heads=4, ff_dim=64)
    ).eval()
    hands_body, _, _ = _inputs(seed=1)
    hands_text, _, _ = _inputs(seed=2)
    keys = []
    for block in model.blocks:
        block.attention.register_forward_hook(
            lambda module, args, output: keys.append(args[1].clone())
        )
    out = model(hands_body, hands_text)
    assert out.shape == hands_body.shape and len(keys) == 4
    embedded_body, embedded_text = model._embed(hands_body), model._embed(hands_text)
    for index, key in enumerate(keys):
        torch.testing.assert_close(key, embedded_text if index % 2 == 0 else embedded_body)


def test_blender_output_depends_on_both_streams():
    model = CrossAttentionBlender(
        BlenderConfig(latent_dim=32, num_layers=2, num_heads=4, ff_dim=64)
    ).eval()
    hands_body, _, _ = _inputs(seed=1)
    hands_text, _, _ = _inputs(seed=2)
    out = model(hands_body, hands_text)
    assert not torch.allclose(out, model(hands_body + 1, hands_text))
    assert not torch.allclose(out, model(hands_body, hands_text + 1))
    with pytest.raises(ValueError, match="differ"):
        model(hands_body, hands_text[:, :5])


def test_text_residual_blender_starts_at_the_text_hands_and_learns_a_correction():
    config = BlenderConfig(latent_dim=32, num_layers=2, num_heads=4, ff_dim=64, residual="text")
    model = CrossAttentionBlender(config)
    hands_body, _, _ = _inputs(seed=1)
    hands_text, _, _ = _inputs(seed=2)
    # Untrained, it returns X_T exactly, whatever the body hands are.
    torch.testing.assert_close(model.eval()(hands_body, hands_text), hands_text)
    torch.testing.assert_close(model(hands_body * 3, hands_text), hands_text)
    # One optimiser step towards a target moves the output off X_T, and the correction now
    # reads the body stream (the zero output layer does not block the gradient).
    optimizer = torch.optim.SGD(model.parameters(), lr=0.1)
    model.train()
    (model(hands_body, hands_text) - hands_body).abs().mean().backward()
    optimizer.step()
    model.eval()
    out = model(hands_body, hands_text)
    assert not torch.allclose(out, hands_text)
    assert not torch.allclose(out, model(hands_body + 1, hands_text))
    with pytest.raises(ValueError, match="residual"):
        BlenderConfig(residual="body")
    # Without projection X_T is local hands: adding it to global hands is refused.
    with pytest.raises(ValueError, match="residual"):
        ModelConfig(hand_projection=False, blender=config)


def test_config_validation():
    with pytest.raises(ValueError, match="divisible"):
        DenoiserConfig(latent_dim=30, num_heads=4)
    with pytest.raises(ValueError, match="condition_dropout"):
        DenoiserConfig(condition_dropout=1.0)


def test_text_statistics_standardise_inputs_and_set_the_null_to_the_mean():
    model = HandDenoiser(DenoiserConfig(text_dim=16, **TINY)).eval()
    table = torch.randn(50, 16) * 0.03 + 0.5
    model.set_text_statistics(table)
    torch.testing.assert_close(model.text_shift, table.mean(0))
    torch.testing.assert_close(model.null_text.detach(), table.mean(0))
    hands, _, _ = _inputs()
    t = torch.tensor([10, 10])
    # The mean embedding, standardised, is the zero vector: same output as a zero projection input.
    with torch.no_grad():
        out_mean = model(hands, t, text=table.mean(0).expand(2, 16))
        model.text_projection.weight.zero_()
        out_zero_weight = model(hands, t, text=table[:2])
    torch.testing.assert_close(out_mean, out_zero_weight, atol=1e-5, rtol=0)
    with pytest.raises(ValueError, match="no text"):
        HandDenoiser(DenoiserConfig(body_joints=22, **TINY)).set_text_statistics(table)
