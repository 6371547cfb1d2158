"""Slot memories, SRM and TMM against hand-computed values."""

import pytest
import torch
import torch.nn.functional as F
from bilateral_helpers import reference_srm

from bilateral.models import SlotMemory, SpatialResidualMemory, TemporalMotionMemory
from bilateral.models import memory as memory_module


def test_read_is_softmax_of_cosine_over_temperature():
    memory = SlotMemory(slots=2, dim=2, temperature=0.5)
    memory.bank = torch.tensor([[1.0, 0.0], [0.0, 2.0]])
    query = torch.tensor([[3.0, 3.0]])  # cosine 1/√2 to both slots: equal weights
    torch.testing.assert_close(memory.read(query), torch.tensor([[0.5, 1.0]]))
    query = torch.tensor([[1.0, 0.0]])  # cosines 1 and 0, divided by 0.5
    weights = torch.softmax(torch.tensor([2.0, 0.0]), dim=0)
    torch.testing.assert_close(memory.read(query), (weights @ memory.bank)[None])
    torch.testing.assert_close(memory.nearest(query), torch.tensor([[1.0, 0.0]]))


def test_update_moves_the_argmax_slot_by_momentum():
    memory = SlotMemory(slots=2, dim=2, momentum=0.8)
    memory.bank = torch.tensor([[1.0, 0.0], [0.0, 1.0]])
    query = torch.tensor([[1.0, 0.1], [2.0, 0.0]])  # both pick slot 0
    value = torch.tensor([[0.0, 5.0], [10.0, 5.0]])  # mean (5, 5)
    memory.update(query, value)
    torch.testing.assert_close(memory.bank, torch.tensor([[0.8 + 1.0, 1.0], [0.0, 1.0]]))


def test_srm_matches_equation_two_and_shifts_one_frame():
    torch.manual_seed(0)
    srm = SpatialResidualMemory(dim=4, slots=3, momentum=0.8, temperature=0.1).eval()
    hand, body = torch.randn(2, 5, 4), torch.randn(2, 5, 4)
    output = srm(hand, body)
    torch.testing.assert_close(output[:, 0], hand[:, 0])
    b, t = 1, 2
    residual = srm.memory.read(body[b, t])  # F_Δ^t (4,)
    dependency = torch.softmax(residual[:, None] @ hand[b, t][None, :], dim=-1)  # (4, 4)
    expected = hand[b, t] + hand[b, t] @ dependency
    torch.testing.assert_close(output[b, t + 1], expected)


def test_srm_updates_its_bank_only_in_training():
    srm = SpatialResidualMemory(dim=4, slots=3, momentum=0.8, temperature=0.1)
    before = srm.memory.bank.clone()
    srm.eval()(torch.randn(1, 3, 4), torch.randn(1, 3, 4))
    torch.testing.assert_close(srm.memory.bank, before)
    srm.train()(torch.randn(1, 3, 4), torch.randn(1, 3, 4))
    assert not torch.equal(srm.memory.bank, before)


def test_tmm_reweights_by_a_softmax_over_frames():
    torch.manual_seed(0)
    tmm = TemporalMotionMemory(dim=4, frames=6, slots=3, momentum=0.8, temperature=0.1).eval()
    hand, body = torch.randn(2, 6, 4), torch.randn(2, 6, 4)
    output = tmm(hand, body)
    body_motion = tmm.motion_encoder(body.transpose(1, 2))[:, 0]
    weights = F.softmax(tmm.memory.read(body_motion), dim=-1)  # (2, 6), sums to 1 over frames
    torch.testing.assert_close(weights.sum(-1), torch.ones(2))
    torch.testing.assert_close(output, hand * (1 + weights[..., None]))


def test_memories_pass_gradients_to_queries():
    srm = SpatialResidualMemory(dim=4, slots=3, momentum=0.8, temperature=0.1)
    body = torch.randn(1, 3, 4, requires_grad=True)
    srm(torch.randn(1, 3, 4), body).sum().backward()
    assert body.grad is not None and torch.isfinite(body.grad).all() and body.grad.abs().sum() > 0


@pytest.mark.parametrize("grad", [False, True])
@pytest.mark.parametrize("frames_per_chunk", [1, 3, None])
def test_srm_is_equation_two_on_every_frame(monkeypatch, grad, frames_per_chunk):
    dim = 8
    if frames_per_chunk is not None:  # 30 rows in several chunks (of 3: the last one short)
        monkeypatch.setattr(memory_module, "_OUTER_PRODUCT_ELEMENTS", frames_per_chunk * dim**2)
    torch.manual_seed(0)
    srm = SpatialResidualMemory(dim=dim, slots=5, momentum=0.8, temperature=0.1).eval()
    hand, body = torch.randn(3, 11, dim), torch.randn(3, 11, dim)
    with torch.set_grad_enabled(grad):
        torch.testing.assert_close(srm(hand, body), reference_srm(srm, hand, body))


def test_srm_at_paper_width_is_equation_two():
    torch.manual_seed(0)
    srm = SpatialResidualMemory(dim=128, slots=64, momentum=0.8, temperature=0.1).eval()
    hand, body = 0.2 * torch.randn(2, 40, 128), torch.randn(2, 40, 128)  # 78 frames: 5 chunks
    with torch.no_grad():
        torch.testing.assert_close(srm(hand, body), reference_srm(srm, hand, body))


def test_srm_of_one_frame_keeps_it():
    srm = SpatialResidualMemory(dim=4, slots=3, momentum=0.8, temperature=0.1).eval()
    hand = torch.randn(2, 1, 4)
    for grad in (False, True):
        with torch.set_grad_enabled(grad):
            torch.testing.assert_close(srm(hand, torch.randn(2, 1, 4)), hand)
