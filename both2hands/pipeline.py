"""``Both2HandsPipeline``: text and/or body motion in, two-hand motion out.

The pipeline owns everything around the networks: it resamples the body to the model's frame
rate, cuts long sequences into overlapping windows (cross-faded back together), encodes the text
once per request, runs the reverse diffusion of both branches in one loop, projects the text
branch onto the body (eq. 8), blends, converts global hand features back to SMPL-H axis-angle,
and returns the result at the input's frame rate and length.

The body branch is the model's body-to-hand denoiser (``body_branch="diffusion"``, the paper) or
any installed ``both2hands.branches.BodyBranch`` plug-in, such as ``"bilateral"``: its hands
take the place of the body denoiser's samples before blending.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch

from both2hands.checkpoint import LoadedModel, load_model_folder, save_model_folder
from both2hands.config import check_guidance, check_precision
from both2hands.diffusion import MotionDiffusion
from both2hands.geometry import (
    HAND_JOINTS,
    PARENTS,
    inverse_kinematics,
    matrix_to_axis_angle,
    rot6d_to_matrix,
)
from both2hands.motion import Motion, load_motion, resample
from both2hands.projection import blender_text_input, project_normalized
from both2hands.sampling import BranchSamples, blend, sample_branches

if TYPE_CHECKING:
    from both2hands.branches import BodyBranch

__all__ = ["DEFAULT_MODEL_PATH", "Both2HandsPipeline", "GenerationResult"]

DEFAULT_MODEL_PATH = Path(__file__).resolve().parent / "assets" / "default_model"
_OVERLAP = 30
"""Frames shared by consecutive windows, cross-faded linearly (1 s at 30 fps), at most a quarter
of the window."""
_WINDOWS_PER_CHUNK = 32
"""Windows sampled in one batch; bounds memory for inputs of any length."""


@dataclass(frozen=True)
class _Settings:
    """How one call samples: the arguments of ``Both2HandsPipeline.__call__`` of that name."""

    sampler: str
    num_steps: int | None
    guidance: float
    blend_passes: int
    show_progress: bool
    precision: str


@dataclass(frozen=True)
class GenerationResult:
    """Generated hands for each condition and sample.

    Attributes:
        hand_pose: ``(samples, frames, 90)`` axis-angle of joints 22–51 (left 15, right 15), at
            the input's frame rate and length.
        hands_global: ``(samples, frames, 30, 9)`` global hand features of the result.
        motions: one ``Motion`` per sample: the input body with the generated hands.
        timings: seconds spent per phase (``encode``, ``sample``, ``convert``).
    """

    hand_pose: np.ndarray
    hands_global: torch.Tensor
    motions: list[Motion]
    timings: dict[str, float] = field(default_factory=dict)

    def save(self, path: str | Path) -> list[Path]:
        """Write AMASS ``.npz`` files (atomically); several samples go to ``NAME_000.npz``, ...

        With one sample the file is ``path`` itself; with K samples they are ``path`` with
        ``_000``, ``_001``, ... before the suffix. Return the paths written.
        """
        from both2hands.motion import save_amass

        path = Path(path)
        if len(self.motions) == 1:
            targets = [path]
        else:
            targets = [
                path.with_name(f"{path.stem}_{index:03d}{path.suffix}")
                for index in range(len(self.motions))
            ]
        for motion, target in zip(self.motions, targets, strict=True):
            save_amass(target, motion)
        return targets


def neutral_body(num_frames: int, fps: float = 30.0) -> Motion:
    """Return a still body at rest, arms hanging (the synthetic data's rest pose), for text-only use."""
    from both2hands.motion.synthetic.body import ARM_TARGETS, arm_rotations

    body_pose = np.zeros((21, 3))
    for side, joints in (("left", (13, 16, 18, 20)), ("right", (14, 17, 19, 21))):
        rest = arm_rotations(np.array(ARM_TARGETS["rest"]), side)  # collar, shoulder, elbow, wrist
        body_pose[[joint - 1 for joint in joints]] = rest
    return Motion(
        root_translation=np.zeros((num_frames, 3)),
        root_orient=np.zeros((num_frames, 3)),
        body_pose=np.repeat(body_pose[None], num_frames, axis=0),
        hand_pose=np.zeros((num_frames, 30, 3)),
        fps=fps,
        source="<neutral body>",
    )


def _window_starts(num_frames: int, window: int, overlap: int) -> list[int]:
    if num_frames <= window:
        return [0]
    stride = window - overlap
    starts = list(range(0, num_frames - window + 1, stride))
    if starts[-1] != num_frames - window:
        starts.append(num_frames - window)
    return starts


def _crossfade(
    windows: torch.Tensor, starts: list[int], num_frames: int, window: int
) -> torch.Tensor:
    """Return ``(samples, frames, ...)`` from overlapping ``windows`` ``(n, samples, window, ...)``.

    Each window's weight ramps linearly up over the frames it shares with its predecessor and
    down over those it shares with its successor, so weights sum to one everywhere.
    """
    length = min(window, num_frames)
    total = torch.zeros(windows.shape[1], num_frames, *windows.shape[3:], dtype=windows.dtype)
    weight_sum = torch.zeros(num_frames, dtype=windows.dtype)
    for index, start in enumerate(starts):
        weights = torch.ones(length, dtype=windows.dtype)
        if index > 0:
            shared = starts[index - 1] + length - start
            weights[:shared] = torch.linspace(0, 1, shared + 2, dtype=windows.dtype)[1:-1]
        if index + 1 < len(starts):
            shared = start + length - starts[index + 1]
            weights[length - shared :] = torch.linspace(1, 0, shared + 2, dtype=windows.dtype)[1:-1]
        view = (slice(None), *([None] * (windows.dim() - 3)))
        total[:, start : start + length] += windows[index, :, :length] * weights[view]
        weight_sum[start : start + length] += weights
    return total / weight_sum[(slice(None), *([None] * (windows.dim() - 3)))]


class Both2HandsPipeline:
    """Generates two-hand motion for text and/or body conditions with a trained model.

    >>> pipe = Both2HandsPipeline.from_pretrained()                 # doctest: +SKIP
    >>> result = pipe(text="make a fist", body="seq.npz", seed=0)   # doctest: +SKIP
    >>> result.hand_pose.shape                                      # doctest: +SKIP
    (1, frames, 90)
    """

    def __init__(
        self, model: LoadedModel, text_encoder=None, device: torch.device | str = "cpu"
    ) -> None:
        self.model = model
        self.device = torch.device(device)
        self.diffusion = MotionDiffusion(model.config.diffusion)
        self._text_encoder = text_encoder
        self._body_branches: dict[str, BodyBranch] = {}

    @classmethod
    def from_pretrained(
        cls,
        path: str | Path | None = None,
        device: torch.device | str = "cpu",
        text_encoder_checkpoint: str | Path | None = None,
    ) -> Both2HandsPipeline:
        """Return a pipeline for a model folder (default: the model shipped in the package).

        ``text_encoder_checkpoint`` says where the CLIP weights lie on this machine when the
        model was trained with ``clip-vit-l-14``.
        """
        folder = DEFAULT_MODEL_PATH if path is None else Path(path)
        if path is None and not (folder / "config.json").is_file():
            raise FileNotFoundError(
                f"{folder}: the default model is not installed; pass a model folder "
                "(e.g. runs/both2hands/model) or train one with scripts/train_default.sh."
            )
        model = load_model_folder(folder, device=device)
        overrides = (
            {} if text_encoder_checkpoint is None else {"checkpoint": str(text_encoder_checkpoint)}
        )
        from both2hands.text import build_text_encoder

        encoder = build_text_encoder(model.config.text_encoder, **overrides)
        return cls(model, encoder, device)

    def save_pretrained(self, path: str | Path) -> Path:
        """Write this pipeline's model folder to ``path``."""
        return save_model_folder(
            path, self.model.config, self.model.networks, self.model.stats, self.model.skeleton
        )

    @property
    def text_encoder(self):
        """Return the text encoder the model was trained with."""
        if self._text_encoder is None:
            from both2hands.text import build_text_encoder

            self._text_encoder = build_text_encoder(self.model.config.text_encoder)
        return self._text_encoder

    def body_branch(self, name: str, checkpoint: str | Path | None = None) -> BodyBranch:
        """Return the installed body branch ``name`` (loaded once; ``checkpoint``: its default).

        Raises:
            ValueError: no such branch is installed (the message lists the installed ones).
        """
        key = f"{name}@{checkpoint}"
        if key not in self._body_branches:
            from both2hands.branches import load_body_branch

            self._body_branches[key] = load_body_branch(name, checkpoint)
        return self._body_branches[key]

    def _body_motion(self, body: Motion | str | Path | None, num_frames: int | None) -> Motion:
        if isinstance(body, Motion):
            return body
        if body is None:
            return neutral_body(num_frames or self.model.config.window, self.model.config.fps)
        return load_motion(body)

    def _body_features(self, motion: Motion) -> torch.Tensor:
        """Return normalised ``C_B`` ``(frames, 22, 9)`` at the model's frame rate."""
        body = motion.features(self.model.skeleton).body_global
        return self.model.stats["body"].normalize(body).to(self.device)

    def __call__(
        self,
        text: str | Sequence[str] | None = None,
        body: Motion | str | Path | Sequence[Motion | str | Path] | None = None,
        num_samples: int = 1,
        seed: int = 0,
        sampler: str = "dpm",
        num_steps: int | None = None,
        guidance: float | None = None,
        blend_passes: int = 3,
        num_frames: int | None = None,
        show_progress: bool = False,
        body_branch: str | BodyBranch = "diffusion",
        precision: str = "float32",
    ) -> GenerationResult | list[GenerationResult]:
        """Return generated hands for a text and/or a body (lists give a list of results).

        Args:
            text: an instruction such as ``"make a fist"``, or None for body-only generation.
            body: a ``Motion``, an AMASS ``.npz`` path, ``FILE.p#INDEX`` / ``FOLDER#INDEX``, or
                None for text-only generation on a still neutral body of ``num_frames`` frames.
            num_samples: samples per condition.
            seed: random seed; the same seed gives the same result.
            sampler, num_steps: ``"dpm"`` (default, 20 steps), ``"ddim"`` (50) or ``"ddpm"``
                (the paper's 1000 ancestral steps).
            guidance: classifier-free guidance scale of the text branch (1: none, the paper);
                None: the model's ``config.guidance`` (the shipped model: 2.5).
            blend_passes: blending passes (paper: 3).
            body_branch: ``"diffusion"`` (the model's body-to-hand denoiser, the paper), the
                name of an installed body-branch plug-in (``"bilateral"``), or a ``BodyBranch``.
            precision: ``"float32"``, or ``"bfloat16"``: the denoisers under autocast, faster on
                CPUs with bfloat16 instructions and on GPUs, with slightly different results
                (measured in docs/results.md).
        """
        check_precision(precision)
        if isinstance(body_branch, str) and body_branch != "diffusion":
            body_branch = self.body_branch(body_branch)
        if guidance is None:
            guidance = self.model.config.guidance
        else:
            check_guidance(guidance)
        texts = [text] if text is None or isinstance(text, str) else list(text)
        bodies = [body] if body is None or isinstance(body, Motion | str | Path) else list(body)
        if len(texts) != len(bodies):
            if len(texts) == 1:
                texts = texts * len(bodies)
            elif len(bodies) == 1:
                bodies = bodies * len(texts)
            else:
                raise ValueError(
                    f"Got {len(texts)} texts and {len(bodies)} bodies; pass one or equally many."
                )
        if num_samples < 1:
            raise ValueError(f"num_samples must be at least 1, got {num_samples}.")
        results = [
            self._generate(
                t,
                self._body_motion(b, num_frames),
                b is not None,
                num_samples,
                seed,
                _Settings(sampler, num_steps, guidance, blend_passes, show_progress, precision),
                None if isinstance(body_branch, str) else body_branch,
            )
            for t, b in zip(texts, bodies, strict=True)
        ]
        single = (text is None or isinstance(text, str)) and (
            body is None or isinstance(body, Motion | str | Path)
        )
        return results[0] if single else results

    def _generate(
        self,
        text: str | None,
        motion: Motion,
        has_body: bool,
        num_samples: int,
        seed: int,
        settings: _Settings,
        body_branch: BodyBranch | None = None,
    ) -> GenerationResult:
        if text is None and not has_body:
            raise ValueError("Give a text, a body motion or both.")
        if motion.num_frames < 2:
            raise ValueError(
                f"{motion.source}: the body motion has {motion.num_frames} frame(s); at least 2 are needed."
            )
        config = self.model.config
        timings: dict[str, float] = {}
        clock = time.perf_counter()
        text_embedding = None
        if text is not None:
            text_denoiser = self.model.networks["text_denoiser"]
            text_embedding = text_denoiser.encode_text(self.text_encoder, [text]).to(self.device)
        timings["encode"] = time.perf_counter() - clock

        clock = time.perf_counter()
        at_model_rate = motion if motion.fps == config.fps else resample(motion, config.fps)
        body = self._body_features(at_model_rate)
        frames = body.shape[0]
        starts = _window_starts(frames, config.window, min(_OVERLAP, config.window // 4))
        length = min(config.window, frames)
        windows = torch.stack(
            [body[start : start + length] for start in starts]
        )  # (n, length, 22, 9)
        generator = torch.Generator().manual_seed(seed)
        branch_windows = None
        if has_body and body_branch is not None:
            branch_hands = self._branch_hands(body_branch, at_model_rate, num_samples, seed)
            branch_windows = torch.stack(  # (n, samples, length, 30, 9)
                [branch_hands[:, start : start + length] for start in starts]
            )
        chunks = []
        for first in range(0, len(starts), _WINDOWS_PER_CHUNK):
            chunk = windows[first : first + _WINDOWS_PER_CHUNK]
            chunks.append(
                self._sample_windows(
                    chunk,
                    text_embedding,
                    has_body,
                    num_samples,
                    settings,
                    generator,
                    None
                    if branch_windows is None
                    else branch_windows[first : first + _WINDOWS_PER_CHUNK].flatten(0, 1),
                )
            )
        hands = torch.cat(chunks)  # (n, samples, length, 30, 9), physical units
        hands = _crossfade(hands.cpu(), starts, frames, config.window)
        timings["sample"] = time.perf_counter() - clock

        clock = time.perf_counter()
        body_physical = self.model.stats["body"].denormalize(body.cpu())
        hand_pose = self._to_axis_angle(hands, body_physical)  # (samples, frames, 30, 3)
        outputs = []
        for sample in hand_pose.numpy().astype(np.float64):
            generated = at_model_rate.with_hands(sample)
            if generated.fps != motion.fps or generated.num_frames != motion.num_frames:
                generated = resample(generated, motion.fps, num_frames=motion.num_frames)
            # Keep the input's own body, extras and metadata; only the hands are new.
            outputs.append(
                replace(
                    motion, hand_pose=generated.hand_pose, source=f"{motion.source} (generated)"
                )
            )
        hands_global = torch.stack([m.features(self.model.skeleton).hands_global for m in outputs])
        timings["convert"] = time.perf_counter() - clock
        return GenerationResult(
            hand_pose=np.stack([m.hand_pose.reshape(m.num_frames, 90) for m in outputs]),
            hands_global=hands_global,
            motions=outputs,
            timings=timings,
        )

    def _sample_windows(
        self,
        body: torch.Tensor,
        text: torch.Tensor | None,
        has_body: bool,
        num_samples: int,
        settings: _Settings,
        generator: torch.Generator,
        branch_hands: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Return physical global hands ``(windows, samples, frames, 30, 9)`` for body windows.

        ``branch_hands`` ``(windows * samples, frames, 30, 9)``, normalised, are a plug-in body
        branch's hands, used instead of sampling the body denoiser.
        """
        count, frames = body.shape[:2]
        batch = count * num_samples
        body = body.repeat_interleave(num_samples, dim=0)
        networks, stats = self.model.networks, self.model.stats
        texts = None if text is None else text.expand(batch, *text.shape[1:])
        use_denoiser = has_body and branch_hands is None
        if use_denoiser or text is not None:
            samples = sample_branches(
                self.diffusion,
                (batch, frames, 30, 9),
                body_denoiser=networks["body_denoiser"] if use_denoiser else None,
                body=body,
                text_denoiser=networks["text_denoiser"] if text is not None else None,
                text=texts,
                sampler=settings.sampler,
                num_steps=settings.num_steps,
                guidance=settings.guidance,
                clamp=self.model.config.clamp,
                generator=generator,
                show_progress=settings.show_progress,
                precision=settings.precision,
            )
        else:
            samples = BranchSamples(hands_body=None, hands_local=None)
        if branch_hands is not None:
            samples = replace(samples, hands_body=branch_hands.to(self.device))
        with torch.inference_mode():
            if samples.hands_local is not None:
                projected = project_normalized(
                    samples.hands_local, body, stats, self.model.skeleton
                )
            if samples.hands_body is not None and samples.hands_local is not None:
                text_input = blender_text_input(
                    samples.hands_local, projected, self.model.config.hand_projection
                )
                hands = blend(
                    networks["blender"],
                    samples.hands_body,
                    text_input,
                    passes=settings.blend_passes,
                )
            else:
                hands = samples.hands_body if samples.hands_local is None else projected
            physical = stats["hands_global"].denormalize(hands)
        return physical.reshape(count, num_samples, frames, 30, 9)

    def _branch_hands(
        self, branch: BodyBranch, motion: Motion, num_samples: int, seed: int
    ) -> torch.Tensor:
        """Return a plug-in branch's normalised global hands ``(samples, frames, 30, 9)``.

        ``motion`` is at the model's frame rate; it is resampled to the branch's and back.
        """
        at_branch_rate = motion if branch.fps == motion.fps else resample(motion, branch.fps)
        poses = branch.hand_poses([at_branch_rate], num_samples=num_samples, seed=seed)[0]
        expected = (num_samples, at_branch_rate.num_frames, 30, 3)
        if tuple(poses.shape) != expected:
            raise ValueError(
                f"body branch {branch.name!r} returned hands of shape {tuple(poses.shape)}, "
                f"expected {expected}."
            )
        features = []
        for pose in np.asarray(poses, dtype=np.float64):
            if at_branch_rate is not motion:  # back to the model's rate; the body stays the input's
                pose = resample(
                    at_branch_rate.with_hands(pose), motion.fps, num_frames=motion.num_frames
                ).hand_pose
            features.append(motion.with_hands(pose).features(self.model.skeleton).hands_global)
        return self.model.stats["hands_global"].normalize(torch.stack(features).float())

    def _to_axis_angle(self, hands: torch.Tensor, body: torch.Tensor) -> torch.Tensor:
        """Return local hand axis-angle ``(samples, frames, 30, 3)`` from global hand features.

        ``hands`` ``(samples, frames, 30, 9)``; ``body`` physical ``C_B`` ``(frames, 22, 9)``
        gives the wrists' global rotations that the hand rotations are made relative to.
        """
        samples = hands.shape[0]
        body_rotations = rot6d_to_matrix(body[..., 3:].double()).expand(samples, -1, -1, -1, -1)
        hand_rotations = rot6d_to_matrix(hands[..., 3:].double())
        full = torch.cat((body_rotations, hand_rotations), dim=-3)
        local = inverse_kinematics(full, PARENTS)[..., HAND_JOINTS, :, :]
        return matrix_to_axis_angle(local).float()
