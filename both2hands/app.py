"""The web app of ``both2hands app``: type a prompt, pick a body, watch and download the hands.

Built on Gradio (the optional ``app`` extra). The page takes a text, a body (an upload: AMASS
SMPL+H or SMPL-X ``.npz``, a ``.bvh`` of a common rig, a BOTH57M ``.p`` with a clip index; the
shipped example body; or a still body of N frames) and the sampling settings. It answers in
chained steps, so that the hands never wait for the pictures:

1. the request's time and its parts, and the downloads: an ``.npz`` per sample (an SMPL-X body
   keeps its layout) and a ``.bvh`` per sample (the user's own file with new fingers when a BVH
   came in, else the SMPL-H rig);
2. a 3D view of the first sample (glTF in Gradio's 3D viewer) and its ``.glb`` download;
3. a strip of frames of every sample;
4. an MP4 animation of the first sample with hand close-ups.

The model is loaded once, before the server starts. Each step runs one request at a time and
the queue is bounded, so a busy server answers "queue full" instead of piling up work. Every file
the app or Gradio writes (uploads, outputs, Gradio's cache) lies in one temporary folder that
``serve`` removes when the server stops; request folders older than the last few are removed
while it runs. A bad input is shown in the page as one line (``gr.Error``), never a traceback.
"""

from __future__ import annotations

import html
import os
import shutil
import tempfile
import time
import uuid
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path

import gradio as gr

from both2hands.diffusion import SAMPLERS
from both2hands.motion import Motion, load_motion, resample, save_bvh
from both2hands.motion.gltf import save_gltf
from both2hands.motion.io import save_like_source
from both2hands.pipeline import Both2HandsPipeline

__all__ = [
    "BODY_SOURCES",
    "EXAMPLE_BODY",
    "EXAMPLE_PROMPTS",
    "AppLimits",
    "HandsApp",
    "ServedApp",
    "serve",
]

EXAMPLE_BODY = Path(__file__).resolve().parents[1] / "examples" / "body.npz"
"""The 10-second example body of a source checkout (absent from a wheel install)."""

EXAMPLE_PROMPTS = (
    "make a fist with both hands",
    "wave with the right hand",
    "point forward with the left index finger",
    "spread the fingers of both hands",
    "give a thumbs up with the right hand",
)
BODY_SOURCES = ("example body", "still body", "upload")
UPLOAD_SUFFIXES = (".npz", ".bvh", ".p", ".pkl")
_ANIMATION_FPS = 15.0  # previews are drawn at half the model's rate: half the drawing time
_KEPT_REQUESTS = 32  # step folders kept on disk (Gradio has copied their files by then)


@dataclass(frozen=True)
class AppLimits:
    """What one request may ask for (a shared server's guard rails).

    Attributes:
        max_upload_mb: largest uploaded file, in megabytes.
        max_text_chars: longest prompt.
        max_seconds: longest body motion, in seconds (uploads and still bodies).
        max_samples: most samples per request.
        max_steps: most sampler steps.
        queue_size: requests that may wait in the queue; more are refused.
    """

    max_upload_mb: float = 100.0
    max_text_chars: int = 300
    max_seconds: float = 120.0
    max_samples: int = 8
    max_steps: int = 1000
    queue_size: int = 16


def _fail(message: str) -> gr.Error:
    """Return the one-line page error of ``message`` (escaped: Gradio shows it as HTML)."""
    return gr.Error(html.escape(message.splitlines()[0], quote=False), print_exception=False)


@contextmanager
def _timed(timings: dict[str, float], name: str) -> Iterator[None]:
    """Add the seconds the block takes to ``timings[name]``."""
    clock = time.perf_counter()
    yield
    timings[name] = timings.get(name, 0.0) + time.perf_counter() - clock


TIMINGS = {"most likely": 0.0, "drawn": 1.0}
"""The app's timing choices: each hand's most likely tenth of the window, or one drawn from the
model's timing head (``Both2HandsPipeline.__call__``'s ``timing_temperature``)."""


def _own_timing(temperature: float) -> str:
    """Return the choice nearest a model's own timing temperature."""
    return min(TIMINGS, key=lambda name: abs(TIMINGS[name] - temperature))


def _body_controls(source: str) -> tuple[dict, dict, dict]:
    """Return visibility updates of the upload, clip index and still-body frames controls."""
    return (
        gr.update(visible=source == "upload"),
        gr.update(visible=source == "upload"),
        gr.update(visible=source == "still body"),
    )


@dataclass(frozen=True)
class _Result:
    """What the preview steps draw: the prompt (None: body only), one motion per sample, and
    the files already offered for download."""

    prompt: str | None
    motions: list[Motion]
    downloads: list[str]


class HandsApp:
    """The page and its steps around one loaded pipeline.

    The steps (``generate``, then ``view3d``, ``strip`` and ``animate`` on its result) are plain
    methods that the page's events call, so they can be tested without a server; ``blocks()``
    builds the page.
    """

    def __init__(
        self, pipe: Both2HandsPipeline, workdir: str | Path, limits: AppLimits | None = None
    ) -> None:
        self.pipe = pipe
        self.workdir = Path(workdir)
        self.limits = limits or AppLimits()
        self.example_body = load_motion(EXAMPLE_BODY) if EXAMPLE_BODY.is_file() else None

    def warm_up(self) -> None:
        """Run one request through every step and remove its files, so that the first user
        does not pay the one-time costs (lazy imports, first kernels, font caches)."""
        source = "example body" if self.example_body is not None else "still body"
        status, _, result = self.generate(EXAMPLE_PROMPTS[0], source)
        short = replace(result, motions=[motion.slice(0, 4) for motion in result.motions])
        self.view3d(short, status)
        self.strip(short, status)
        self.animate(short, status)
        shutil.rmtree(self.workdir / "requests", ignore_errors=True)

    # --- inputs -------------------------------------------------------------------------------

    def _request_folder(self) -> Path:
        requests = self.workdir / "requests"
        requests.mkdir(parents=True, exist_ok=True)
        for old in sorted(requests.iterdir(), key=lambda p: p.stat().st_mtime)[
            : -_KEPT_REQUESTS + 1
        ]:
            shutil.rmtree(old, ignore_errors=True)
        folder = requests / uuid.uuid4().hex
        folder.mkdir()
        return folder

    def _text(self, text: str | None) -> str | None:
        text = (text or "").strip()
        if len(text) > self.limits.max_text_chars:
            raise _fail(
                f"The prompt has {len(text)} characters; at most "
                f"{self.limits.max_text_chars} are allowed."
            )
        return text or None

    def _upload(self, upload: str | None, clip_index: float | None) -> Motion:
        if not upload:
            raise _fail("Body 'upload' is chosen but no file was uploaded; add a file.")
        path = Path(upload)
        suffix = path.suffix.lower()
        if suffix not in UPLOAD_SUFFIXES:
            raise _fail(
                f"{path.name}: unknown body file type {suffix or '(none)'}; expected one of "
                f"{', '.join(UPLOAD_SUFFIXES)}."
            )
        size_mb = path.stat().st_size / 1e6
        if size_mb > self.limits.max_upload_mb:
            raise _fail(
                f"{path.name}: {size_mb:.1f} MB is over the upload limit of "
                f"{self.limits.max_upload_mb:g} MB."
            )
        if suffix in (".p", ".pkl"):
            index = 0 if clip_index is None else int(clip_index)
            if index < 0:
                raise _fail(f"Clip index must be 0 or more, got {index}.")
            return load_motion(f"{path}#{index}")
        return load_motion(path)

    def _body(
        self, source: str, upload: str | None, clip_index: float | None, frames: float | None
    ) -> tuple[Motion | None, int | None, Path | None]:
        """Return the body motion (None: a still body), the frames of a still body and the
        body's file (outputs keep its format)."""
        if source == "still body":
            count = int(frames or self.pipe.model.config.window)
            most = int(self.limits.max_seconds * self.pipe.model.config.fps)
            if not 2 <= count <= most:
                raise _fail(f"A still body needs 2 to {most} frames, got {count}.")
            return None, count, None
        if source == "example body":
            if self.example_body is None:
                raise _fail("The example body is not installed here; upload a body instead.")
            motion, path = self.example_body, EXAMPLE_BODY
        elif source == "upload":
            motion, path = self._upload(upload, clip_index), Path(upload)
        else:
            raise _fail(
                f"Unknown body source {source!r}; expected one of {', '.join(BODY_SOURCES)}."
            )
        if motion.duration > self.limits.max_seconds:
            raise _fail(
                f"{Path(motion.source).name}: the body lasts {motion.duration:.1f} s; this server "
                f"takes at most {self.limits.max_seconds:g} s."
            )
        return motion, None, path

    def _when(self, left: float | None, right: float | None) -> dict[str, float] | None:
        """Return the hands' told times as ``when``, or None where neither is told."""
        when = {}
        for hand, value in (("left", left), ("right", right)):
            if value is None:
                continue
            if not 0.0 <= float(value) <= 1.0:
                raise _fail(
                    f"When the {hand} hand moves must be a fraction of the clip in [0, 1] (0: its "
                    f"start, 1: its end), or empty for the model's choice; got {value}."
                )
            when[hand] = float(value)
        if when and not self.pipe.model.config.text_denoiser.timing_bins:
            raise _fail("This model has no timing bins: leave when the hands move empty.")
        return when or None

    def _settings(
        self, num_samples: float, steps: float | None, guidance: float | None
    ) -> tuple[int, int | None, float | None]:
        samples = int(num_samples)
        if not 1 <= samples <= self.limits.max_samples:
            raise _fail(f"Samples must be 1 to {self.limits.max_samples}, got {samples}.")
        count = None if not steps else int(steps)
        if count is not None and not 1 <= count <= self.limits.max_steps:
            raise _fail(f"Steps must be 1 to {self.limits.max_steps} (0: the sampler's default).")
        return samples, count, None if guidance is None else float(guidance)

    # --- handlers -----------------------------------------------------------------------------

    def generate(
        self,
        text: str | None,
        body_source: str,
        upload: str | None = None,
        clip_index: float | None = 0,
        still_frames: float | None = None,
        num_samples: float = 1,
        seed: float = 0,
        guidance: float | None = None,
        sampler: str = "dpm",
        steps: float | None = 0,
        timing: str | None = None,
        left_when: float | None = None,
        right_when: float | None = None,
    ) -> tuple[str, list[str], _Result]:
        """Return the request's status line (its seconds and their parts), the downloads (an
        ``.npz`` and a ``.bvh`` per sample) and the result for the preview steps. ``timing``
        is a key of ``TIMINGS`` (a model with timing bins), None the model's own setting;
        ``left_when`` and ``right_when`` tell a hand when it moves, as a fraction of the clip
        (``Both2HandsPipeline.__call__``'s ``when``; None: the model chooses).

        Raises:
            gr.Error: one line naming what was wrong with the input.
        """
        clock = time.perf_counter()
        prompt = self._text(text)
        samples, step_count, guidance = self._settings(num_samples, steps, guidance)
        if sampler not in SAMPLERS:
            raise _fail(f"Unknown sampler {sampler!r}; expected one of {', '.join(SAMPLERS)}.")
        if timing is not None and timing not in TIMINGS:
            raise _fail(f"Unknown timing {timing!r}; expected one of {', '.join(TIMINGS)}.")
        when = self._when(left_when, right_when)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                body, frames, source = self._body(body_source, upload, clip_index, still_frames)
                if prompt is None and body is None:
                    raise _fail("Type a prompt, or choose a body to generate hands for.")
                loaded = time.perf_counter()
                result = self.pipe(
                    text=prompt,
                    body=body,
                    num_samples=samples,
                    seed=int(seed),
                    sampler=sampler,
                    num_steps=step_count,
                    guidance=guidance,
                    num_frames=frames,
                    timing_temperature=None if timing is None else TIMINGS[timing],
                    when=when,
                )
                parts = {"body": loaded - clock, **result.timings}
                downloads = self._write(result.motions, source, parts)
            except (ValueError, OSError) as error:
                raise _fail(self._public(str(error), upload)) from None
        for warning in caught:
            gr.Warning(html.escape(self._public(str(warning.message), upload), quote=False))
        motion = result.motions[0]
        status = (
            f"**{time.perf_counter() - clock:.2f} s** for {samples} sample(s) of "
            f"{motion.num_frames} frames ({motion.duration:.1f} s at {motion.fps:g} fps): "
            + ", ".join(f"{name} {seconds:.2f} s" for name, seconds in parts.items())
        )
        return status, downloads, _Result(prompt, result.motions, downloads)

    def _write(
        self, motions: list[Motion], source: Path | None, timings: dict[str, float]
    ) -> list[str]:
        """Return the paths of an ``.npz`` and a ``.bvh`` per motion, written in a new request
        folder (removed again if any write fails).

        The ``.npz`` keeps an SMPL-X body file's layout (AMASS SMPL+H otherwise); a BVH body
        gets its own file back with new finger channels, any other body the SMPL-H rig.
        """
        folder = self._request_folder()
        stems = ["hands"] if len(motions) == 1 else [f"hands_{k:03d}" for k in range(len(motions))]
        own_rig = source is not None and source.suffix.lower() == ".bvh"
        try:
            with _timed(timings, "npz"):
                for motion, stem in zip(motions, stems, strict=True):
                    save_like_source(folder / f"{stem}.npz", motion, source)
            with _timed(timings, "bvh"):
                for motion, stem in zip(motions, stems, strict=True):
                    if own_rig:
                        save_like_source(folder / f"{stem}.bvh", motion, source)
                    else:
                        save_bvh(folder / f"{stem}.bvh", motion, self.pipe.model.skeleton)
        except BaseException:
            shutil.rmtree(folder, ignore_errors=True)
            raise
        return [str(folder / f"{stem}{suffix}") for suffix in (".npz", ".bvh") for stem in stems]

    def view3d(self, result: _Result | None, status: str) -> tuple[str | None, list[str], str]:
        """Return a GLB of the first sample (None before any result), the downloads with it
        added and the status line with its time added."""
        if result is None:
            return None, [], status
        clock = time.perf_counter()
        glb = self._request_folder() / "hands.glb"
        save_gltf(glb, result.motions[0], self.pipe.model.skeleton)
        seconds = time.perf_counter() - clock
        return str(glb), [*result.downloads, str(glb)], f"{status}; 3D view {seconds:.2f} s"

    def strip(self, result: _Result | None, status: str) -> tuple[str | None, str]:
        """Return a PNG strip of every sample (None before any result) and the status line
        with the strip's time added."""
        if result is None:
            return None, status
        from both2hands.render import render_strip

        clock = time.perf_counter()
        label = result.prompt or "body-conditioned hands"
        titles = [f"{label} (sample {k})" for k in range(len(result.motions))]
        strip = render_strip(
            result.motions,
            self._request_folder() / "strip.png",
            titles=titles,
            skeleton=self.pipe.model.skeleton,
        )
        return str(strip), f"{status}; strip {time.perf_counter() - clock:.2f} s"

    def animate(self, result: _Result | None, status: str) -> tuple[str | None, str]:
        """Return an MP4 of the first sample (None before any result) and the status line with
        the animation's time added."""
        if result is None:
            return None, status
        from both2hands.render import render_motion

        clock = time.perf_counter()
        motion = result.motions[0]
        if motion.fps > _ANIMATION_FPS:
            motion = resample(motion, _ANIMATION_FPS)
        video = render_motion(
            motion,
            self._request_folder() / "hands.mp4",
            skeleton=self.pipe.model.skeleton,
            title=f"{result.prompt or 'body-conditioned hands'} (sample 0)",
        )
        return str(video), f"{status}; animation {time.perf_counter() - clock:.2f} s"

    @staticmethod
    def _public(message: str, upload: str | None) -> str:
        """Return ``message`` with the server's upload path replaced by the file's name."""
        if upload:
            message = message.replace(str(Path(upload)), Path(upload).name)
        return message

    # --- page ---------------------------------------------------------------------------------

    def blocks(self) -> gr.Blocks:
        """Return the page (not launched)."""
        config = self.pipe.model.config
        sources = BODY_SOURCES if self.example_body is not None else BODY_SOURCES[1:]
        with gr.Blocks(
            title="both2hands", analytics_enabled=False, delete_cache=(600, 3600)
        ) as page:
            gr.Markdown(
                "# both2hands\nTwo-hand motion (SMPL-H, 30 finger joints) from a text and/or a "
                "body motion."
            )
            with gr.Row():
                with gr.Column():
                    text = gr.Textbox(
                        label="What the hands do",
                        placeholder="e.g. make a fist with both hands",
                        max_length=self.limits.max_text_chars,
                        elem_id="prompt",
                    )
                    gr.Examples(examples=[[p] for p in EXAMPLE_PROMPTS], inputs=[text])
                    body_source = gr.Radio(list(sources), value=sources[0], label="Body")
                    upload = gr.File(
                        label="Body file: AMASS/SMPL-X .npz, BVH (Mixamo, CMU, SMPL-H), BOTH57M .p",
                        file_types=list(UPLOAD_SUFFIXES),
                        type="filepath",
                        visible=sources[0] == "upload",
                    )
                    with gr.Row():
                        clip_index = gr.Number(
                            value=0,
                            precision=0,
                            minimum=0,
                            label="Clip index (.p files)",
                            visible=sources[0] == "upload",
                        )
                        still_frames = gr.Number(
                            value=config.window,
                            precision=0,
                            minimum=2,
                            label=f"Still body frames ({config.fps:g} fps)",
                            visible=sources[0] == "still body",
                        )
                    with gr.Accordion("Advanced", open=False):
                        num_samples = gr.Slider(
                            1, self.limits.max_samples, value=1, step=1, label="Samples"
                        )
                        seed = gr.Number(value=0, precision=0, label="Seed")
                        guidance = gr.Slider(
                            0.1,
                            10.0,
                            value=config.guidance,
                            step=0.1,
                            label="Text guidance (1: none)",
                        )
                        sampler = gr.Dropdown(list(SAMPLERS), value="dpm", label="Sampler")
                        steps = gr.Number(
                            value=0,
                            precision=0,
                            minimum=0,
                            label="Steps (0: the sampler's default)",
                        )
                        timed = bool(config.text_denoiser.timing_bins)
                        timing = gr.Radio(
                            list(TIMINGS),
                            value=_own_timing(config.text_denoiser.timing_temperature)
                            if timed
                            else None,
                            label="When the hands move (a model with timing bins)",
                            visible=timed,
                        )
                        left_when, right_when = (
                            gr.Number(
                                value=None,
                                minimum=0,
                                maximum=1,
                                label=f"The {hand} hand moves at (0: the clip's start, 1: its "
                                "end; empty: the model's choice)",
                                visible=timed,
                            )
                            for hand in ("left", "right")
                        )
                    submit = gr.Button("Generate", variant="primary", elem_id="generate")
                with gr.Column():
                    status = gr.Markdown(elem_id="status")
                    view3d = gr.Model3D(
                        label="3D view (first sample; drag to turn)",
                        clear_color=(0.32, 0.34, 0.38, 1.0),
                        elem_id="view3d",
                    )
                    video = gr.Video(
                        label="Animation (first sample)", autoplay=True, loop=True, elem_id="video"
                    )
                    strip = gr.Image(label="Frames", type="filepath", elem_id="strip")
                    downloads = gr.File(
                        label="Downloads", file_count="multiple", elem_id="downloads"
                    )
            result = gr.State()
            body_source.change(
                _body_controls,
                inputs=[body_source],
                outputs=[upload, clip_index, still_frames],
                api_visibility="private",
                queue=False,
            )
            submit.click(
                self.generate,
                inputs=[
                    text,
                    body_source,
                    upload,
                    clip_index,
                    still_frames,
                    num_samples,
                    seed,
                    guidance,
                    sampler,
                    steps,
                    timing,
                    left_when,
                    right_when,
                ],
                outputs=[status, downloads, result],
                api_name="generate",
                concurrency_limit=1,
            ).success(
                self.view3d,
                inputs=[result, status],
                outputs=[view3d, downloads, status],
                api_name="view3d",
                concurrency_limit=1,
            ).success(
                self.strip,
                inputs=[result, status],
                outputs=[strip, status],
                api_name="strip",
                concurrency_limit=1,
            ).success(
                self.animate,
                inputs=[result, status],
                outputs=[video, status],
                api_name="animate",
                concurrency_limit=1,
            )
        return page


@dataclass(frozen=True)
class ServedApp:
    """A running app: its ``url`` and the temporary ``folder`` of all its files."""

    url: str
    folder: Path


@contextmanager
def serve(
    pipe: Both2HandsPipeline,
    host: str = "127.0.0.1",
    port: int = 7860,
    limits: AppLimits | None = None,
    quiet: bool = False,
    warm_up: bool = True,
    folder: str | Path | None = None,
) -> Iterator[ServedApp]:
    """Run the app in a background thread; yield where it is; stop it and remove its files after.

    Every file of the app and of Gradio (uploads, cache, outputs) lies in one folder, removed on
    exit: ``folder`` (an empty one) or a new temporary one; ``GRADIO_TEMP_DIR`` points into it
    while the server runs. Gradio reads that variable once more when it is first imported, for
    one empty folder of its own: set it to ``FOLDER/gradio`` before importing Gradio (as
    ``both2hands app`` does) to keep that one inside too. ``warm_up``: run one request through
    every step before serving (``HandsApp.warm_up``).
    """
    limits = limits or AppLimits()
    root = Path(tempfile.mkdtemp(prefix="both2hands-app-")) if folder is None else Path(folder)
    previous = os.environ.get("GRADIO_TEMP_DIR")
    os.environ["GRADIO_TEMP_DIR"] = str(root / "gradio")
    page = None
    try:
        app = HandsApp(pipe, root, limits)
        if warm_up:
            app.warm_up()
        page = app.blocks()
        page.queue(max_size=limits.queue_size, default_concurrency_limit=1)
        page.launch(
            server_name=host,
            server_port=port,
            prevent_thread_lock=True,
            max_file_size=int(limits.max_upload_mb * 1e6),
            quiet=quiet,
            ssr_mode=False,
            footer_links=[],
        )
        yield ServedApp(page.local_url, root)
    finally:
        if page is not None:
            page.close()
        if previous is None:
            os.environ.pop("GRADIO_TEMP_DIR", None)
        else:
            os.environ["GRADIO_TEMP_DIR"] = previous
        shutil.rmtree(root, ignore_errors=True)
