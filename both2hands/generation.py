"""The generation core: for a batch of requests, the text-branch, body-branch and blended hands.

Every place that generates hands with a BOTH2Hands model is a thin client of ``generate_hands``:
``Both2HandsPipeline`` (one or many requests, with file formats and frame rates around it), the
evaluation protocol's rows (``both2hands.evaluation.generation``) and the gesture gate
(``both2hands.evaluation.gate``); stage-2 training samples its blender inputs with the same
per-batch step, ``sample_normalized_branches`` (on windows the training bank has already framed
and normalised). For each request it cuts the body into the model's windows
(``both2hands.motion.windows``), samples the windows of many requests in shared batches (padded
to a common length, with a padding mask), projects the text branch onto the body (eq. 8), blends,
and cross-fades the windows back into whole sequences.

Noise. With ``noise="request"`` each request draws its initial noise from its own generator seeded
with ``seed`` (or its own entry of a sequence of seeds), in the order a single-request call draws
it, so a request gets the same hands alone or batched with others (up to float rounding of the
shared batch; the ancestral steps of ``ddpm`` draw from the batch's first request's generator, so
for ``ddpm`` this holds for single requests only). With ``noise="batch"`` one generator draws
every batch's noise in turn (the evaluation protocol's stream).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import torch
from torch import nn

from both2hands.checkpoint import LoadedModel
from both2hands.config import check_timing_temperature, check_when
from both2hands.diffusion import MotionDiffusion
from both2hands.geometry import NormalizationStats, Skeleton, hand_pose_from_global
from both2hands.geometry.frames import CanonicalFrame, window_frames
from both2hands.geometry.joint_limits import limit_hand_pose
from both2hands.motion.windows import generation_starts, overlap_add
from both2hands.projection import blender_text_input, project_normalized
from both2hands.sampling import blend, sample_branches

__all__ = [
    "GENERATED_ROWS",
    "HandRequest",
    "HandRows",
    "SamplingSettings",
    "generate_hands",
    "local_hand_pose",
    "sample_normalized_branches",
]

GENERATED_ROWS = ("text_branch", "body_branch", "both2hands")
"""The hands one sampling run gives: the text branch projected onto the body (``X_T``), the body
branch (``X_B``, the body denoiser's or a plug-in's) and the two blended (the model's output)."""


@dataclass(frozen=True)
class SamplingSettings:
    """How hands are sampled (the arguments of ``Both2HandsPipeline.__call__`` of that name).

    ``guidance`` None means the model's ``config.guidance``; ``timing_temperature`` None the text
    denoiser's own ``timing_temperature`` (a model with timing bins).
    """

    sampler: str = "dpm"
    num_steps: int | None = None
    guidance: float | None = None
    blend_passes: int = 3
    precision: str = "float32"
    show_progress: bool = False
    timing_temperature: float | None = None
    when: tuple[float | None, float | None] | None = None
    """Each hand's activity time ``(left, right)`` as a fraction of the clip (None: chosen by
    the model); a mapping such as ``{"right": 0.2}`` is turned into the pair (``check_when``)."""

    def __post_init__(self) -> None:
        if self.timing_temperature is not None:
            check_timing_temperature(self.timing_temperature)
        object.__setattr__(self, "when", check_when(self.when))


@dataclass(frozen=True)
class HandRequest:
    """One condition to generate hands for, at the model's frame rate.

    Attributes:
        body: the body condition ``C_B`` ``(frames, 22, 9)``, physical, in the clip's own frame.
        text: the text denoiser's input for one text (``HandDenoiser.encode_text`` of one text,
            ``(1, ...)``), or None for no text branch.
        body_denoiser: run the model's body-to-hand denoiser as the body branch.
        branch_hands: a plug-in body branch's global hands ``(samples, frames, 30, 9)``, physical,
            in the clip's frame, used as the body branch instead of the denoiser; None for none.
        up_axis: the clip's up axis (``"y"`` or ``"z"``).
    """

    body: torch.Tensor
    text: torch.Tensor | None = None
    body_denoiser: bool = True
    branch_hands: torch.Tensor | None = None
    up_axis: str = "y"

    def __post_init__(self) -> None:
        if self.body_denoiser and self.branch_hands is not None:
            raise ValueError("A request has one body branch: the denoiser or plug-in hands.")
        if self.text is None and not self.body_denoiser and self.branch_hands is None:
            raise ValueError("A request needs a text, a body branch or both.")

    @property
    def branches(self) -> tuple[bool, bool, bool]:
        """``(text, body denoiser, plug-in hands)``: which inputs the request's windows use."""
        return self.text is not None, self.body_denoiser, self.branch_hands is not None


@dataclass(frozen=True)
class HandRows:
    """Physical global hands ``(samples, frames, 30, 9)`` of one request, in the request's own
    frame; None where not run."""

    text_branch: torch.Tensor | None
    body_branch: torch.Tensor | None
    both2hands: torch.Tensor | None

    @property
    def output(self) -> torch.Tensor:
        """Return the request's result: blended when both branches ran, else the one that did."""
        for hands in (self.both2hands, self.body_branch, self.text_branch):
            if hands is not None:
                return hands
        raise ValueError("No branch was run.")


@dataclass(frozen=True)
class _Window:
    request: int
    start: int
    length: int


def _pad(tensors: Sequence[torch.Tensor], length: int, dim: int, repeat: bool) -> torch.Tensor:
    """Stack ``tensors`` padded along ``dim`` to ``length``: repeating the last frame, or zeros."""
    padded = []
    for tensor in tensors:
        extra = length - tensor.shape[dim]
        if extra:
            tail = tensor.narrow(dim, tensor.shape[dim] - 1, 1)
            shape = list(tail.shape)
            shape[dim] = extra
            fill = tail.expand(shape) if repeat else tensor.new_zeros(shape)
            tensor = torch.cat((tensor, fill), dim=dim)
        padded.append(tensor)
    return torch.stack(padded)


class _RequestNoise:
    """Per-request initial noise, drawn as a single-request call draws it (see module docstring)."""

    def __init__(
        self,
        requests: Sequence[HandRequest],
        windows: dict[int, list[_Window]],
        num_samples: int,
        per_batch: int,
        seeds: Sequence[int],
    ) -> None:
        self.generators = [torch.Generator().manual_seed(seed) for seed in seeds]
        self.noise: dict[tuple[int, int], dict[str, torch.Tensor]] = {}
        for index, request in enumerate(requests):
            own = windows[index]
            for first in range(0, len(own), per_batch):
                chunk = own[first : first + per_batch]
                shape = (len(chunk) * num_samples, chunk[0].length, 30, 9)
                drawn = {
                    name: torch.randn(shape, generator=self.generators[index]).unflatten(
                        0, (len(chunk), num_samples)
                    )
                    for name in _branch_names(request)
                }
                for position, window in enumerate(chunk):
                    self.noise[(index, window.start)] = {k: v[position] for k, v in drawn.items()}

    def batch(self, chunk: Sequence[_Window], length: int) -> dict[str, torch.Tensor]:
        names = self.noise[(chunk[0].request, chunk[0].start)]
        return {
            name: _pad(
                [self.noise[(w.request, w.start)][name] for w in chunk], length, 1, repeat=False
            ).flatten(0, 1)
            for name in names
        }


def sample_normalized_branches(
    networks: Mapping[str, nn.Module],
    stats: Mapping[str, NormalizationStats],
    skeleton: Skeleton,
    diffusion: MotionDiffusion,
    body: torch.Tensor,
    text: torch.Tensor | None,
    *,
    body_denoiser: bool,
    settings: SamplingSettings,
    guidance: float,
    clamp: float | None = None,
    padding: torch.Tensor | None = None,
    generator: torch.Generator | None = None,
    noise: dict[str, torch.Tensor] | None = None,
) -> tuple[torch.Tensor | None, torch.Tensor | None, torch.Tensor | None]:
    """Sample the branches of a batch of windows already in the networks' frame and normalised:
    return ``(X_B, x_T, X_T)``, the body branch, the text branch's local hands and those
    projected onto the body (eq. 8), each ``(batch, frames, 30, 9)`` normalised (None where the
    branch is not run).

    The step every generating path shares: ``generate_hands`` blends its result; stage-2
    training keeps it as the blender's input (``both2hands.training.stage2_inputs``).

    Args:
        networks: ``body_denoiser`` and ``text_denoiser`` (eval mode).
        stats, skeleton: the model's normalisation statistics and rest skeleton.
        body: the normalised ``C_B`` ``(batch, frames, 22, 9)``; ``text`` the text denoiser's
            input per row, or None for no text branch.
        body_denoiser: run the body branch.
        settings: sampler, steps, precision, progress and timing draw (``guidance`` is the
            explicit argument).
        clamp: x0 clamp in normalised space (the model's ``clamp``).
    """
    samples = sample_branches(
        diffusion,
        (body.shape[0], body.shape[1], 30, 9),
        body_denoiser=networks["body_denoiser"] if body_denoiser else None,
        body=body,
        text_denoiser=networks["text_denoiser"] if text is not None else None,
        text=text,
        sampler=settings.sampler,
        num_steps=settings.num_steps,
        guidance=guidance,
        clamp=clamp,
        padding_mask=padding,
        generator=generator,
        show_progress=settings.show_progress,
        precision=settings.precision,
        noise=noise,
        timing_temperature=settings.timing_temperature,
        when=settings.when,
    )
    projected = None
    if samples.hands_local is not None:
        with torch.inference_mode():
            projected = project_normalized(samples.hands_local, body, stats, skeleton)
    return samples.hands_body, samples.hands_local, projected


def _branch_names(request: HandRequest) -> list[str]:
    """The sampled branches of a request, in the order their noise is drawn."""
    return [
        name
        for name, run in (("body", request.body_denoiser), ("text", request.text is not None))
        if run
    ]


def _sample_batch(
    model: LoadedModel,
    diffusion: MotionDiffusion,
    requests: Sequence[HandRequest],
    chunk: Sequence[_Window],
    num_samples: int,
    settings: SamplingSettings,
    generator: torch.Generator,
    noise: dict[str, torch.Tensor] | None,
) -> dict[str, torch.Tensor]:
    """Return the physical hands of each run row, ``(windows, samples, length, 30, 9)``, in the
    frame the networks saw each window in (``window_frames``), and those frames (None: the
    windows' own)."""
    config, networks, stats = model.config, model.networks, model.stats
    first = requests[chunk[0].request]
    length = max(w.length for w in chunk)
    body = _pad(
        [requests[w.request].body[w.start : w.start + w.length] for w in chunk], length, 0, True
    )
    frame = window_frames(body, [requests[w.request].up_axis for w in chunk], config.frame)
    per_sample = (  # the frames over the samples of each window
        None if frame is None else CanonicalFrame(frame.rotation[:, None], frame.origin[:, None])
    )
    if frame is not None:
        body = frame.apply(body)
    body = stats["body"].normalize(body)
    mask = torch.stack([torch.arange(length) >= w.length for w in chunk])
    padding = mask.repeat_interleave(num_samples, dim=0) if mask.any() else None
    device = next(networks["blender"].parameters()).device
    body = body.to(device).repeat_interleave(num_samples, dim=0)
    text = None
    if first.text is not None:
        text = torch.cat([requests[w.request].text for w in chunk]).to(device)
        text = text.repeat_interleave(num_samples, dim=0)
    guidance = config.guidance if settings.guidance is None else settings.guidance
    hands_body = hands_local = projected = None
    if first.body_denoiser or text is not None:
        branches = sample_normalized_branches(
            networks,
            stats,
            model.skeleton,
            diffusion,
            body,
            text,
            body_denoiser=first.body_denoiser,
            settings=settings,
            guidance=guidance,
            clamp=config.clamp,
            padding=padding,
            generator=generator,
            noise=noise,
        )
        hands_body, hands_local, projected = branches
    if first.branch_hands is not None:
        plugin = [requests[w.request].branch_hands[:, w.start : w.start + w.length] for w in chunk]
        plugin = _pad(plugin, length, 1, repeat=True)
        if per_sample is not None:
            plugin = per_sample.apply(plugin)
        hands_body = stats["hands_global"].normalize(plugin).flatten(0, 1).to(device)
    rows = {}
    with torch.inference_mode():
        if hands_local is not None:
            rows["text_branch"] = projected
        if hands_body is not None:
            rows["body_branch"] = hands_body
        if hands_body is not None and hands_local is not None:
            text_input = blender_text_input(
                hands_local, rows["text_branch"], config.hand_projection
            )
            rows["both2hands"] = blend(
                networks["blender"],
                hands_body,
                text_input,
                passes=settings.blend_passes,
                padding_mask=padding,
            )
        physical = {
            row: stats["hands_global"].denormalize(hands).unflatten(0, (len(chunk), num_samples))
            for row, hands in rows.items()
        }
    return {row: hands.cpu() for row, hands in physical.items()}, frame


def check_model_takes_when(model: LoadedModel) -> None:
    """Raise ``ValueError`` unless ``model`` can be told when a hand moves (timing bins)."""
    if not model.config.text_denoiser.timing_bins:
        raise ValueError(
            "when (--when) tells a hand's timing to a model with timing bins; this model has "
            "none (its text_denoiser.timing_bins is 0)."
        )


def generate_hands(
    model: LoadedModel,
    requests: Sequence[HandRequest],
    num_samples: int = 1,
    settings: SamplingSettings | None = None,
    seed: int | Sequence[int] = 0,
    noise: Literal["request", "batch"] = "request",
    batch_size: int = 32,
) -> list[HandRows]:
    """Return the hands of every request, in order, each ``(samples, frames, 30, 9)`` physical.

    Args:
        model: a loaded BOTH2Hands model folder.
        requests: the conditions, at the model's frame rate.
        num_samples: samples per request.
        settings: the sampler, steps, guidance, blending passes, precision and timing draw.
        seed: seeds all noise; the same arguments give the same hands. With ``noise="request"``
            it may be a sequence, one seed per request.
        noise: ``"request"``: each request's own noise stream; ``"batch"``: one stream over the
            batches (module docstring).
        batch_size: windows × samples sampled in one batch (at least one window).
    """
    settings = settings or SamplingSettings()
    if num_samples < 1:
        raise ValueError(f"num_samples must be at least 1, got {num_samples}.")
    if settings.timing_temperature is not None and not model.config.text_denoiser.timing_bins:
        raise ValueError(
            "timing_temperature (--timing-temperature) chooses each hand's timing in a model with "
            "timing bins; this model has none (its text_denoiser.timing_bins is 0)."
        )
    if settings.when is not None:
        check_model_takes_when(model)
    if settings.when is not None and all(request.text is None for request in requests):
        raise ValueError(
            "when (--when) tells the text branch when a hand moves: give a text as well."
        )
    window = model.config.window
    own: dict[int, list[_Window]] = {}
    for index, request in enumerate(requests):
        frames = request.body.shape[0]
        length = min(window, frames)
        own[index] = [_Window(index, start, length) for start in generation_starts(frames, window)]
    per_batch = max(1, batch_size // num_samples)
    # Requests that run the same branches share batches; similar lengths share a batch.
    groups: dict[tuple[bool, bool, bool], list[_Window]] = {}
    for index, request in enumerate(requests):
        groups.setdefault(request.branches, []).extend(own[index])
    diffusion = MotionDiffusion(model.config.diffusion)
    seeds = [seed] * len(requests) if isinstance(seed, int) else list(seed)
    if len(seeds) != len(requests) or (noise == "batch" and not isinstance(seed, int)):
        raise ValueError(
            f"seed: one int, or one per request with noise='request'; got {len(seeds)} seeds "
            f"for {len(requests)} requests."
        )
    shared = torch.Generator().manual_seed(seed if isinstance(seed, int) else 0)
    streams = (
        _RequestNoise(requests, own, num_samples, per_batch, seeds) if noise == "request" else None
    )
    outputs: dict[tuple[int, int], dict[str, torch.Tensor]] = {}
    frames_of: dict[tuple[int, int], CanonicalFrame] = {}
    for windows in groups.values():
        windows = sorted(windows, key=lambda w: -w.length)
        for first in range(0, len(windows), per_batch):
            chunk = windows[first : first + per_batch]
            length = max(w.length for w in chunk)
            batch_noise = None if streams is None else streams.batch(chunk, length)
            generator = shared if streams is None else streams.generators[chunk[0].request]
            rows, frame = _sample_batch(
                model, diffusion, requests, chunk, num_samples, settings, generator, batch_noise
            )
            for position, w in enumerate(chunk):
                outputs[(w.request, w.start)] = {
                    row: hands[position, :, : w.length] for row, hands in rows.items()
                }
                if frame is not None:
                    frames_of[(w.request, w.start)] = CanonicalFrame(
                        frame.rotation[position], frame.origin[position]
                    )
    results = []
    for index, request in enumerate(requests):
        starts = [w.start for w in own[index]]
        computed = outputs[(index, starts[0])]
        frames = request.body.shape[0]
        rows = {}
        for row in GENERATED_ROWS:
            if row in computed:
                windows = [outputs[(index, s)][row] for s in starts]
                rows[row] = _join(
                    windows, [frames_of.get((index, s)) for s in starts], starts, frames
                )
        results.append(HandRows(**{row: rows.get(row) for row in GENERATED_ROWS}))
    return results


def local_hand_pose(model: LoadedModel, hands: torch.Tensor, body: torch.Tensor) -> torch.Tensor:
    """Return the SMPL-H hand joints ``(samples, frames, 30, 3)`` (axis-angle, float64) of one
    request's physical global hands ``(samples, frames, 30, 9)`` on its ``body``
    ``(frames, 22, 9)``, each joint within the model's ``joint_limits``."""
    return limit_hand_pose(hand_pose_from_global(hands, body), model.config.joint_limits)


def _join(
    windows: list[torch.Tensor],
    frames_of: list[CanonicalFrame | None],
    starts: list[int],
    frames: int,
) -> torch.Tensor:
    """Return one request's windows ``(samples, length, 30, 9)``, each in its own model frame,
    cross-faded into a whole sequence in the request's own frame.

    The cross-fade happens in the first window's frame, where every window is taken first: a
    rigid motion of the whole clip moves all its windows' frames alike, so the blend (of 6D
    rotation rows, which is not equivariant to a change of frame) does not depend on where or
    how the clip stands.
    """
    reference = frames_of[0]
    if reference is not None:
        windows = [
            hands
            if frame is None or _same_frame(frame, reference)
            else _frame_over_samples(reference).apply(_frame_over_samples(frame).undo(hands[None]))[
                0
            ]
            for hands, frame in zip(windows, frames_of, strict=True)
        ]
    joined = overlap_add(torch.stack(windows), starts, frames)
    if reference is None:
        return joined
    return _frame_over_samples(reference).undo(joined[None])[0]


def _same_frame(a: CanonicalFrame, b: CanonicalFrame) -> bool:
    return bool(torch.equal(a.rotation, b.rotation) and torch.equal(a.origin, b.origin))


def _frame_over_samples(frame: CanonicalFrame) -> CanonicalFrame:
    """The frame of one window, for hands ``(1, samples, frames, 30, 9)``."""
    return CanonicalFrame(frame.rotation[None, None], frame.origin[None, None])
