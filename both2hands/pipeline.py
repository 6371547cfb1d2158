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
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch

from both2hands.checkpoint import LoadedModel, load_model_folder, save_model_folder
from both2hands.config import check_guidance, check_precision
from both2hands.diffusion import MotionDiffusion
from both2hands.generation import HandRequest, SamplingSettings, generate_hands, local_hand_pose
from both2hands.geometry.joint_limits import limit_hand_pose
from both2hands.motion import Motion, load_motion, resample

if TYPE_CHECKING:
    from both2hands.branches import BodyBranch

__all__ = ["DEFAULT_MODEL_PATH", "Both2HandsPipeline", "GenerationResult"]

DEFAULT_MODEL_PATH = Path(__file__).resolve().parent / "assets" / "default_model"
_WINDOWS_PER_CHUNK = 32
"""Windows (of each sample) sampled in one batch; bounds memory for inputs of any length."""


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

    def save(
        self,
        path: str | Path,
        write: Callable[[Path, Motion], None] | None = None,
        also: Mapping[Path, Callable[[Path], object]] | None = None,
    ) -> list[Path]:
        """Return the paths written: the samples' AMASS ``.npz`` files, then ``also``'s files.

        With one sample the file is ``path`` itself; with K samples they are ``path`` with
        ``_000``, ``_001``, ... before the suffix. ``write`` (default ``save_amass``) writes one
        file, e.g. ``both2hands.motion.io.save_like_source`` for the body file's own format.
        ``also`` maps further files of the request (a BVH, a preview) to the function writing one
        to the path it is given.

        All or nothing: every file is written to a temporary beside its target and all are renamed
        into place only once all are written (``both2hands.files.staged_writes``), so a failure
        in any leaves no output. Raises ``ValueError`` and writes nothing when any sample's hands
        are not finite.
        """
        from both2hands.files import staged_writes
        from both2hands.motion import save_amass

        path = Path(path)
        if len(self.motions) == 1:
            targets = [path]
        else:
            targets = [
                path.with_name(f"{path.stem}_{index:03d}{path.suffix}")
                for index in range(len(self.motions))
            ]
        for index, motion in enumerate(self.motions):
            # Not expected once inputs and model folders are validated; never written if it is.
            if not np.isfinite(motion.hand_pose).all():
                raise ValueError(
                    f"{targets[index]}: not written: the generated hands of sample {index} are "
                    "not finite (NaN or infinity), so no file of this request was written."
                )
        extra = dict(also or {})
        with staged_writes([*targets, *extra]) as temporaries:
            for motion, temporary in zip(self.motions, temporaries, strict=False):
                (write or save_amass)(temporary, motion)
            for writer, temporary in zip(extra.values(), temporaries[len(targets) :], strict=True):
                writer(temporary)
        return [*targets, *extra]


def neutral_body(num_frames: int, fps: float = 30.0) -> Motion:
    """Return a still body at rest, arms hanging (the synthetic data's rest pose), for text-only use."""
    from both2hands.geometry.rest_pose import rest_body_pose

    body_pose = rest_body_pose()
    return Motion(
        root_translation=np.zeros((num_frames, 3)),
        root_orient=np.zeros((num_frames, 3)),
        body_pose=np.repeat(body_pose[None], num_frames, axis=0),
        hand_pose=np.zeros((num_frames, 30, 3)),
        fps=fps,
        source="<neutral body>",
    )


def hands_at_rate(
    generated: Motion, motion: Motion, joint_limits: Sequence[float] | None
) -> np.ndarray:
    """Return the hands ``(frames, 30, 3)`` of ``generated`` at ``motion``'s rate and length,
    each joint within ``joint_limits`` (degrees; None: as they are).

    Resampling interpolates each joint's rotation along the shortest arc, and between two
    frames that bend a joint far in opposite directions that arc passes beyond either (two turns
    of 100° about opposite axes meet at 180°), so the limits are applied again at the new rate.
    """
    if generated.fps == motion.fps and generated.num_frames == motion.num_frames:
        return generated.hand_pose
    resampled = resample(generated, motion.fps, num_frames=motion.num_frames).hand_pose
    return limit_hand_pose(torch.from_numpy(resampled), joint_limits).numpy()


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
        """Return the physical ``C_B`` ``(frames, 22, 9)`` of ``motion``, in its own frame."""
        return motion.features(self.model.skeleton).body_global

    def __call__(
        self,
        text: str | Sequence[str] | None = None,
        body: Motion | str | Path | Sequence[Motion | str | Path] | None = None,
        num_samples: int = 1,
        seed: int | Sequence[int] = 0,
        sampler: str = "dpm",
        num_steps: int | None = None,
        guidance: float | None = None,
        blend_passes: int = 3,
        num_frames: int | None = None,
        show_progress: bool = False,
        body_branch: str | BodyBranch | None = "diffusion",
        precision: str = "float32",
        timing_temperature: float | None = None,
        when: Mapping[str, float | None] | Sequence[float | None] | None = None,
    ) -> GenerationResult | list[GenerationResult]:
        """Return generated hands for a text and/or a body (lists give a list of results).

        The requests of a list are sampled in shared batches (``both2hands.generation``); each
        gets the hands it would get alone, up to float rounding (for ``ddpm``, whose every step
        draws noise, only a single request is reproducible that way).

        Args:
            text: an instruction such as ``"make a fist"``, or None for body-only generation.
            body: a ``Motion``, an AMASS ``.npz`` path, ``FILE.p#INDEX`` / ``FOLDER#INDEX``, or
                None for text-only generation on a still neutral body of ``num_frames`` frames.
            num_samples: samples per condition.
            seed: random seed; the same seed gives the same result. A list call may give one
                seed per condition: each then gets the hands it gets alone with its seed.
            sampler, num_steps: ``"dpm"`` (default, 20 steps), ``"ddim"`` (50) or ``"ddpm"``
                (the paper's 1000 ancestral steps).
            guidance: classifier-free guidance scale of the text branch (1: none, the paper);
                None: the model's ``config.guidance`` (the shipped model: 1, none).
            blend_passes: blending passes (paper: 3).
            body_branch: ``"diffusion"`` (the model's body-to-hand denoiser, the paper), the
                name of an installed body-branch plug-in (``"bilateral"``), a ``BodyBranch``, or
                None: no body branch, the text branch alone projected onto the body.
            precision: ``"float32"``, or ``"bfloat16"``: the denoisers under autocast, faster on
                CPUs with bfloat16 instructions and on GPUs, with slightly different results
                (measured in docs/results.md).
            timing_temperature: for a model with timing bins (the shipped one), how each hand's
                timing is chosen from the timing head: 0 its most likely tenth of the window
                (one text, one timing), 1 drawn from the head's learned distribution (varied
                timings across seeds), below or above 1 a sharper or flatter draw; None: the
                model's own setting (the shipped model: 0). A model without timing bins refuses
                it.
            when: when a hand moves, told instead of chosen: ``{"right": 0.2}`` centres the right
                hand's motion a fifth of the way into the clip (0: its start, 1: its end; each
                window of the model's length for a longer body), ``{"left": 0.5, "right": 0.8}``
                times both; a hand left out is timed by the model (``timing_temperature``). For a
                model with timing bins; it is told the tenth of the clip that holds the time.
        """
        check_precision(precision)
        if isinstance(body_branch, str) and body_branch != "diffusion":
            body_branch = self.body_branch(body_branch)
        if body_branch is None and text is None:
            raise ValueError("body_branch=None generates from the text alone: give a text.")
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
        seeds = [seed] * len(bodies) if isinstance(seed, int) else list(seed)
        if len(seeds) != len(bodies):
            raise ValueError(
                f"Got {len(seeds)} seeds for {len(bodies)} conditions; pass one or equally many."
            )
        settings = SamplingSettings(
            sampler,
            num_steps,
            guidance,
            blend_passes,
            precision,
            show_progress,
            timing_temperature,
            when,
        )
        motions = [self._body_motion(b, num_frames) for b in bodies]
        results = self._generate(
            texts,
            motions,
            [b is not None for b in bodies],
            num_samples,
            seeds,
            settings,
            body_branch,
        )
        single = (text is None or isinstance(text, str)) and (
            body is None or isinstance(body, Motion | str | Path)
        )
        return results[0] if single else results

    def _request(
        self,
        text: str | None,
        motion: Motion,
        has_body: bool,
        num_samples: int,
        seed: int,
        body_branch: str | BodyBranch | None,
    ) -> tuple[HandRequest, Motion]:
        """Return a request of the generation core and the motion at the model's frame rate."""
        if text is None and not has_body:
            raise ValueError("Give a text, a body motion or both.")
        if motion.num_frames < 2:
            raise ValueError(
                f"{motion.source}: the body motion has {motion.num_frames} frame(s); at least 2 are needed."
            )
        fps = self.model.config.fps
        at_model_rate = motion if motion.fps == fps else resample(motion, fps)
        embedding = None
        if text is not None:
            text_denoiser = self.model.networks["text_denoiser"]
            embedding = text_denoiser.encode_text(self.text_encoder, [text]).to(self.device)
        plugin = None
        if has_body and body_branch not in ("diffusion", None):
            plugin = self._branch_hands(body_branch, at_model_rate, num_samples, seed)
        request = HandRequest(
            body=self._body_features(at_model_rate),
            text=embedding,
            body_denoiser=has_body and body_branch == "diffusion",
            branch_hands=plugin,
            up_axis=motion.up_axis,
        )
        return request, at_model_rate

    def _generate(
        self,
        texts: Sequence[str | None],
        motions: Sequence[Motion],
        has_body: Sequence[bool],
        num_samples: int,
        seeds: Sequence[int],
        settings: SamplingSettings,
        body_branch: str | BodyBranch | None = "diffusion",
    ) -> list[GenerationResult]:
        """Return one result per (text, motion, seed), all sampled in shared batches."""
        timings: dict[str, float] = {}
        clock = time.perf_counter()
        prepared = [
            self._request(t, m, b, num_samples, seed, body_branch)
            for t, m, b, seed in zip(texts, motions, has_body, seeds, strict=True)
        ]
        timings["encode"] = time.perf_counter() - clock

        clock = time.perf_counter()
        rows = generate_hands(
            self.model,
            [request for request, _ in prepared],
            num_samples,
            settings,
            seed=list(seeds),
            noise="request",
            batch_size=_WINDOWS_PER_CHUNK * num_samples,
        )
        timings["sample"] = time.perf_counter() - clock

        clock = time.perf_counter()
        outputs = [
            self._outputs(motion, at_model_rate, request, hands.output)
            for motion, (request, at_model_rate), hands in zip(motions, prepared, rows, strict=True)
        ]
        timings["convert"] = time.perf_counter() - clock
        return [
            GenerationResult(
                hand_pose=np.stack([m.hand_pose.reshape(m.num_frames, 90) for m in generated]),
                hands_global=torch.stack(
                    [m.features(self.model.skeleton).hands_global for m in generated]
                ),
                motions=generated,
                timings=dict(timings),
            )
            for generated in outputs
        ]

    def _outputs(
        self, motion: Motion, at_model_rate: Motion, request: HandRequest, hands: torch.Tensor
    ) -> list[Motion]:
        """Return the input ``motion`` with each sample's hands, at its own rate and length."""
        hand_pose = local_hand_pose(
            self.model, hands, request.body
        ).float()  # (samples, frames, 30, 3)
        outputs = []
        for sample in hand_pose.numpy().astype(np.float64):
            generated = hands_at_rate(
                at_model_rate.with_hands(sample), motion, self.model.config.joint_limits
            )
            # Keep the input's own body, extras and metadata; only the hands are new.
            outputs.append(
                replace(motion, hand_pose=generated, source=f"{motion.source} (generated)")
            )
        return outputs

    def _branch_hands(
        self, branch: BodyBranch, motion: Motion, num_samples: int, seed: int
    ) -> torch.Tensor:
        """Return a plug-in branch's global hands ``(samples, frames, 30, 9)``, physical.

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
        return torch.stack(features).float()
