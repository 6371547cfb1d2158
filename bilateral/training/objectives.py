"""The training objectives of the bilateral model, one ``nn.Module`` per phase.

Each returns a dict of scalar losses whose ``"loss"`` entry is what the phase's optimiser
descends; modules are wrapped so ``accelerate`` can prepare them as a whole.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from bilateral.config import StageOneConfig
from bilateral.data import split_hands
from bilateral.models import MLPAutoencoder, MotionDiscriminator
from bilateral.pss import PrototypicalSampler

__all__ = ["AutoencoderObjective", "StageOneObjective", "StageTwoObjective"]

Losses = dict[str, torch.Tensor]


class AutoencoderObjective(nn.Module):
    """Pre-training of the single-hand autoencoder and of the perceptual autoencoder ``φ``.

    Both reconstruct standardised frames with an L1 loss: the single-hand one each hand
    ``(frames, 2, 45)`` (one network for either hand), ``φ`` both hands ``(frames, 90)``.
    """

    def __init__(self, single_hand: MLPAutoencoder, perceptual: MLPAutoencoder) -> None:
        super().__init__()
        self.single_hand = single_hand
        self.perceptual = perceptual

    def forward(self, hands: torch.Tensor) -> Losses:
        """Return the losses of standardised hand frames ``(frames, 90)``."""
        single = F.l1_loss(self.single_hand(split_hands(hands)), split_hands(hands))
        perceptual = F.l1_loss(self.perceptual(hands), hands)
        return {"loss": single + perceptual, "single_hand": single, "perceptual": perceptual}


class StageOneObjective(nn.Module):
    """Eq. 10: ``L_rec + L_adv + L_perc + 0.5 L_dis`` for the generator; the discriminator's loss.

    ``L_dis`` (eq. 1) compares the disentangled features ``F_SH`` with the frozen single-hand
    encoder's features of the true hands ``E(h)`` and their decodings: ``‖E(h) − F_SH‖₁ +
    ‖D(E(h)) − D(F_SH)‖₁``. ``L_perc = ‖φ(H) − φ(H̃)‖₁`` with the frozen perceptual encoder.
    ``L_adv`` is the non-saturating GAN loss (binary cross-entropy on the logits).
    """

    def __init__(
        self,
        network: nn.Module,
        single_hand: MLPAutoencoder,
        perceptual: MLPAutoencoder,
        discriminator: MotionDiscriminator,
        config: StageOneConfig,
    ) -> None:
        super().__init__()
        self.network = network
        self.single_hand = single_hand
        self.perceptual = perceptual
        self.discriminator = discriminator
        self.config = config

    def _generator(self, body: torch.Tensor, hands: torch.Tensor) -> tuple[Losses, torch.Tensor]:
        config = self.config
        output = self.network(body)
        predicted = output.hands
        losses = {"rec": F.l1_loss(predicted, hands)}
        if config.perc_loss:
            target = self.perceptual.encode(hands)
            losses["perc"] = F.l1_loss(self.perceptual.encode(predicted), target)
        if config.dis_loss and output.single_hand_features is not None:
            target = self.single_hand.encode(split_hands(hands))
            features = output.single_hand_features
            decoded = self.single_hand.decode(features)
            losses["dis"] = F.l1_loss(features, target) + F.l1_loss(
                decoded, self.single_hand.decode(target)
            )
        if config.adv_loss:
            logits = self.discriminator(predicted)
            losses["adv"] = F.binary_cross_entropy_with_logits(logits, torch.ones_like(logits))
        weights = {"rec": 1.0, "perc": config.perc_weight, "dis": config.dis_weight}
        weights["adv"] = config.adv_weight
        total = sum(weights[name] * value for name, value in losses.items())
        return {"loss": total, **losses}, predicted

    def forward(self, body: torch.Tensor, hands: torch.Tensor) -> Losses:
        """Return generator losses, plus ``"disc"``: the discriminator's loss on detached output.

        ``loss`` only reaches the generator (the discriminator's parameters receive no gradient
        from it: they are excluded from the generator's optimiser and their gradients are
        cleared before ``disc`` is back-propagated).
        """
        losses, predicted = self._generator(body, hands)
        if self.config.adv_loss:
            real = self.discriminator(hands)
            fake = self.discriminator(predicted.detach())
            losses["disc"] = F.binary_cross_entropy_with_logits(
                real, torch.ones_like(real)
            ) + F.binary_cross_entropy_with_logits(fake, torch.zeros_like(fake))
        return losses


class StageTwoObjective(nn.Module):
    """PSS training on clean frames: generator (eq. 11) plus sampling-header loss (eq. 8)."""

    def __init__(self, sampler: PrototypicalSampler, perceptual: MLPAutoencoder) -> None:
        super().__init__()
        self.sampler = sampler
        self.perceptual = perceptual

    def forward(self, hands: torch.Tensor, generator: torch.Generator | None = None) -> Losses:
        """Return the losses of standardised hand frames ``(frames, 90)``."""
        with torch.no_grad():
            features = self.perceptual.encode(hands)
        losses = self.sampler.losses(features, hands, generator)
        return {
            "loss": losses.generator + losses.header,
            "generator": losses.generator,
            "header": losses.header,
            "prior_energy": losses.prior_energy,
            "posterior_energy": losses.posterior_energy,
        }
