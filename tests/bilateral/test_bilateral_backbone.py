"""Stage one: every Table 4 switch builds, predicts the right shape and trains (finite grads);
the forward (attention straight via SDPA, SRM in chunks, both hands in one batched pass in
inference) is the reference computation."""

import copy
from dataclasses import replace

import pytest
import torch
from bilateral_helpers import TINY_STAGE_ONE, reference_stage_one
from torch import nn

from bilateral.config import StageOneConfig
from bilateral.models import MLPAutoencoder, MotionDiscriminator, build_stage_one
from bilateral.models.backbone import _attend, _decode
from bilateral.training.objectives import StageOneObjective

VARIANTS = {
    "full": {},
    "baseline": {"variant": "baseline"},
    "no_srm_no_tmm": {"srm": False, "tmm": False},
    "tmm_before_srm": {"tmm_before_srm": True},
    "shared_hand_weights": {"shared_hand_weights": True},
    "no_losses": {"dis_loss": False, "perc_loss": False, "adv_loss": False},
}


@pytest.mark.parametrize("name", VARIANTS)
def test_variant_predicts_and_trains(name):
    torch.manual_seed(0)
    config = replace(TINY_STAGE_ONE, **VARIANTS[name])
    network = build_stage_one(config, frames=64)
    objective = StageOneObjective(
        network,
        MLPAutoencoder(45, 32, 16),
        MLPAutoencoder(90, 32, 16),
        MotionDiscriminator(90, 8),
        config,
    )
    losses = objective(torch.randn(2, 64, 24), torch.randn(2, 64, 90))
    expected = {"loss", "rec"} | {
        key
        for key, on in (
            ("perc", config.perc_loss),
            ("adv", config.adv_loss),
            ("disc", config.adv_loss),
        )
        if on
    }
    if config.dis_loss and config.variant == "full":
        expected.add("dis")
    assert set(losses) == expected
    losses["loss"].backward()
    grads = [p.grad for p in network.parameters() if p.grad is not None]
    assert grads and all(torch.isfinite(g).all() for g in grads)
    output = network.eval()(torch.randn(3, 64, 24))
    assert output.hands.shape == (3, 64, 90)
    if config.variant == "full":
        assert output.single_hand_features.shape == (3, 64, 2, 16)
    else:
        assert output.single_hand_features is None


def test_total_loss_is_equation_ten():
    torch.manual_seed(0)
    objective = StageOneObjective(
        build_stage_one(TINY_STAGE_ONE),
        MLPAutoencoder(45, 32, 16),
        MLPAutoencoder(90, 32, 16),
        MotionDiscriminator(90, 8),
        TINY_STAGE_ONE,
    )
    losses = objective(torch.randn(2, 64, 24), torch.randn(2, 64, 90))
    expected = losses["rec"] + losses["adv"] + losses["perc"] + 0.5 * losses["dis"]
    torch.testing.assert_close(losses["loss"], expected)


def test_shared_hand_weights_share_one_branch(tmp_path):
    from safetensors.torch import load_file, save_file

    shared = build_stage_one(replace(TINY_STAGE_ONE, shared_hand_weights=True))
    separate = build_stage_one(TINY_STAGE_ONE)
    assert len(shared.hand_branches) == 1 and len(separate.hand_branches) == 2
    branch = sum(p.numel() for p in separate.hand_branches[1].parameters())
    total = sum(p.numel() for p in separate.parameters())
    assert sum(p.numel() for p in shared.parameters()) == total - branch
    save_file(shared.state_dict(), str(tmp_path / "shared.safetensors"))  # no aliased tensors
    assert load_file(str(tmp_path / "shared.safetensors")).keys() == shared.state_dict().keys()
    calls = []
    shared.hand_branches[0].register_forward_hook(lambda *_: calls.append(1))
    shared.eval()(torch.randn(1, 64, 24))
    assert len(calls) == 2  # both hands go through the one branch


def test_tmm_before_srm_changes_the_order():
    calls = []
    network = build_stage_one(replace(TINY_STAGE_ONE, tmm_before_srm=True)).eval()
    network.srm[0].register_forward_hook(lambda *_: calls.append("srm"))
    network.tmm[0].register_forward_hook(lambda *_: calls.append("tmm"))
    network(torch.randn(1, 64, 24))
    assert calls == ["tmm", "srm"]


@pytest.mark.parametrize("training", [False, True])
@pytest.mark.parametrize("kind", ["self", "cross"])
def test_attend_is_multihead_attention(kind, training):
    torch.manual_seed(0)
    attention = nn.MultiheadAttention(16, 4, dropout=0.5, batch_first=True).train(training)
    query = torch.randn(3, 10, 16)
    context = query if kind == "self" else torch.randn(3, 7, 16)
    torch.manual_seed(1)
    expected, _ = attention(query, context, context, need_weights=False)
    torch.manual_seed(1)  # the same dropout masks: same draws, same memory layout
    actual = _attend(attention, query, context)
    torch.testing.assert_close(actual, expected, rtol=1e-5, atol=1e-6)
    assert actual.stride() == expected.stride()


@pytest.mark.parametrize("training", [False, True])
def test_decode_is_the_transformer_decoder(training):
    torch.manual_seed(0)
    network = build_stage_one(TINY_STAGE_ONE).train(training)
    target, memory = torch.randn(2, 64, 16), torch.randn(2, 64, 16)
    torch.manual_seed(1)
    expected = network.decoder(target, memory)
    torch.manual_seed(1)
    torch.testing.assert_close(
        _decode(network.decoder, target, memory), expected, rtol=1e-5, atol=1e-6
    )


def test_paper_size_forward_is_the_reference_computation():
    torch.manual_seed(0)
    network = build_stage_one(StageOneConfig(), frames=64).eval()
    body = torch.randn(5, 64, 24)  # one window pairs the hands, five do not
    with torch.no_grad():
        assert network._pairs_hands(body[:1]) and not network._pairs_hands(body)
        paired, per_hand = network(body[:1]).hands, network._forward_per_hand(body).hands
        expected = reference_stage_one(network, body)
    torch.testing.assert_close(paired, expected[:1], rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(per_hand, expected, rtol=1e-5, atol=1e-5)


def test_training_forward_is_the_reference_computation():
    torch.manual_seed(0)
    network = build_stage_one(replace(TINY_STAGE_ONE, srm_slots=4)).train()
    reference = copy.deepcopy(network)
    body = torch.randn(4, 64, 24)
    torch.manual_seed(1)  # dropout on: the same seed must draw the same masks
    actual = network(body).hands
    torch.manual_seed(1)
    expected = reference_stage_one(reference, body)
    torch.testing.assert_close(actual, expected, rtol=1e-5, atol=1e-5)
    actual.square().mean().backward()
    expected.square().mean().backward()
    for (name, parameter), other in zip(
        network.named_parameters(), reference.parameters(), strict=True
    ):
        torch.testing.assert_close(parameter.grad, other.grad, rtol=1e-4, atol=1e-6, msg=name)
    for (name, bank), other in zip(network.named_buffers(), reference.buffers(), strict=True):
        torch.testing.assert_close(bank, other, msg=name)  # the memories' momentum updates


@pytest.mark.parametrize("name", ["full", "no_srm_no_tmm", "tmm_before_srm", "shared_hand_weights"])
def test_paired_inference_is_the_per_hand_computation(name):
    torch.manual_seed(0)
    network = build_stage_one(replace(TINY_STAGE_ONE, **VARIANTS[name])).eval()
    body = torch.randn(3, 64, 24)
    with torch.no_grad():
        paired, per_hand = network._forward_paired(body), network._forward_per_hand(body)
    torch.testing.assert_close(paired.hands, per_hand.hands, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(paired.single_hand_features, per_hand.single_hand_features)


def test_paired_weights_follow_the_network():
    torch.manual_seed(0)
    network = build_stage_one(TINY_STAGE_ONE).eval()
    body = torch.randn(2, 64, 24)
    with torch.no_grad():
        network._forward_paired(body)
        network.hand_branches[1].cross[0].feed_forward[3].bias.add_(1.0)  # changed in place
        network.srm[0].memory.bank = torch.randn_like(network.srm[0].memory.bank)  # replaced
        torch.testing.assert_close(
            network._forward_paired(body).hands,
            network._forward_per_hand(body).hands,
            rtol=1e-5,
            atol=1e-5,
        )


def test_paired_inference_keeps_the_frame_check():
    network = build_stage_one(TINY_STAGE_ONE).eval()
    with torch.no_grad(), pytest.raises(ValueError, match="64-frame windows"):
        network._forward_paired(torch.randn(1, 32, 24))
