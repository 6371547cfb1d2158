"""Helpers of the bilateral tests: tiny configs, random motions, a tiny random model folder."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from bilateral.config import BilateralConfig, PSSConfig, StageOneConfig
from bilateral.data import BilateralStats
from both2hands.motion import Motion

TINY_STAGE_ONE = StageOneConfig(
    dim=16,
    heads=2,
    body_layers=1,
    hand_layers=1,
    cross_layers=1,
    decoder_layers=1,
    ff_dim=32,
    srm_slots=8,
    tmm_slots=4,
    autoencoder_hidden=32,
    discriminator_dim=8,
)
TINY_PSS = PSSConfig(prototypes=8, noise_dim=4, hidden=16)


def random_motion(frames: int, fps: float = 30.0, seed: int = 0) -> Motion:
    """Return a motion of smooth random rotations (0.3 rad scale)."""
    rng = np.random.default_rng(seed)
    time = np.linspace(0, 2 * np.pi, frames)[:, None]
    phases = rng.uniform(0, 2 * np.pi, 156)
    poses = 0.3 * np.sin(time + phases)
    return Motion.from_poses(poses, np.zeros((frames, 3)), fps=fps, source=f"<random {seed}>")


def write_tiny_bilateral(folder: Path, pss: bool = True, seed: int = 0) -> Path:
    """Write a bilateral model folder of tiny random networks and return it."""
    from bilateral.checkpoint import save_bilateral_model
    from bilateral.model import BilateralModel, build_networks

    torch.manual_seed(seed)
    config = BilateralConfig(
        stage_one=TINY_STAGE_ONE, pss=PSSConfig(**{**TINY_PSS.__dict__, "enabled": pss})
    )
    motion = random_motion(80)
    from bilateral.data import upper_body

    body = torch.from_numpy(upper_body(motion)).float()
    hands = torch.from_numpy(motion.hand_pose.reshape(80, 90)).float()
    model = BilateralModel(config, BilateralStats.fit(body, hands), build_networks(config))
    return save_bilateral_model(folder, model)


def reference_srm(srm, hand: torch.Tensor, body: torch.Tensor) -> torch.Tensor:
    """Return SRM ``(batch, frames, dim)`` as first written: eq. 2 for every frame at once."""
    residual = srm.memory.read(body)
    dependency = torch.softmax(residual[..., :, None] * hand[..., None, :], dim=-1)
    following = hand + torch.einsum("bti,btij->btj", hand, dependency)
    if srm.training:
        srm.memory.update(body, hand)
    return torch.cat((hand[:, :1], following[:, :-1]), dim=1)


def reference_stage_one(network, body: torch.Tensor) -> torch.Tensor:
    """Return the hands ``(batch, frames, 90)`` of a full stage-one network, computed the way
    it was before its inference was optimised: SRM by ``reference_srm``, every attention and
    the decoder through the stock ``nn.MultiheadAttention`` and ``nn.TransformerDecoder``.

    Memories in the default order (SRM then TMM) and one branch per hand.
    """
    body_features = network.body_encoder(body)
    single = torch.stack([mlp(body_features) for mlp in network.disentangle], dim=2)
    body_queries = network.body_transformer(network.positions(body_features))
    branches = []
    for side, branch in enumerate(network.hand_branches):
        hand = reference_srm(network.srm[side], single[:, :, side], body_features)
        hand = network.tmm[side](hand, body_features)
        keys_values = branch.hand_transformer(network.positions(hand))
        query = body_queries
        for block in branch.cross:
            context = block.norm_context(keys_values)
            attended, _ = block.attention(
                block.norm_query(query), context, context, need_weights=False
            )
            query = query + attended
            query = query + block.feed_forward(block.norm_ff(query))
        branches.append(query)
    decoded = network.decoder(network.merge(torch.cat(branches, dim=-1)), body_queries)
    return torch.cat([layer(decoded) for layer in network.output_layers], dim=-1)
