"""Animation frames drawn by blitting look like a full matplotlib draw of the same frame."""

import numpy as np
import pytest
from PIL import Image

from both2hands import render
from both2hands.geometry import Skeleton
from both2hands.motion.demo import demo_motion

DPI = 50


@pytest.fixture(scope="module")
def scene():
    motion = demo_motion(num_frames=12)
    return render._scene(motion, Skeleton.default(), np.arange(0, 12, 3))


def _full_draws(scene) -> list[np.ndarray]:
    """Return each frame drawn the slow way: every artist, the clock's text by matplotlib."""
    figure, cell = render._animation_figure(scene, "make a fist", DPI)
    frames = []
    for frame in range(scene.times.size):
        cell.show(frame)
        figure.canvas.draw()
        frames.append(np.asarray(figure.canvas.buffer_rgba())[..., :3].astype(float))
    return frames


def _blitted(scene) -> list[np.ndarray]:
    figure, cell = render._animation_figure(scene, "make a fist", DPI)
    animation, frames = render._Animation(figure, cell), []
    for frame in range(scene.times.size):
        animation.draw(frame)
        frames.append(np.asarray(figure.canvas.buffer_rgba())[..., :3].astype(float))
    return frames


def test_blitted_frames_match_full_draws(scene) -> None:
    full, blitted = _full_draws(scene), _blitted(scene)
    assert len(blitted) == len(full) == 4
    for reference, fast in zip(full, blitted, strict=True):
        assert fast.shape == reference.shape
        difference = np.abs(fast - reference).max(axis=-1)
        # The skeleton and panes are the same pixels; the clock's glyphs (PIL, not matplotlib),
        # pane borders under moving lines and crossings of same-coloured lines (painted as one
        # path, so not blended twice) differ slightly.
        assert difference.mean() < 0.3
        assert (difference > 16).mean() < 0.003
        assert (difference > 96).mean() < 0.002
    # Frames differ from each other (the stick figure moves), so the comparison can fail.
    assert np.abs(blitted[0] - blitted[-1]).mean() > 10 * np.abs(blitted[0] - full[0]).mean()


def test_gif_frames_match_full_draws(scene, tmp_path) -> None:
    motion = demo_motion(num_frames=12)
    out = render.render_motion(motion, tmp_path / "anim.gif", dpi=DPI, title="make a fist")
    full = _full_draws(render._scene(motion, Skeleton.default(), np.arange(12)))
    with Image.open(out) as gif:
        for frame in (0, 5, 11):
            gif.seek(frame)
            pixels = np.asarray(gif.convert("RGB"), dtype=float)
            assert np.abs(pixels - full[frame]).mean() < 2.0


def test_clock_stamp_matches_matplotlib_text_position_and_colour(scene) -> None:
    figure, cell = render._animation_figure(scene, "", DPI)
    cell.show(2)
    figure.canvas.draw()
    reference = np.asarray(figure.canvas.buffer_rgba())[..., :3].astype(float).copy()
    animation = render._Animation(figure, cell)
    for frame in range(3):
        animation.draw(frame)
    stamped = np.asarray(figure.canvas.buffer_rgba())[..., :3].astype(float)
    box = cell.clock.get_window_extent(figure.canvas.get_renderer())
    top = int(figure.bbox.height - box.y1)
    rows = slice(max(top - 2, 0), int(figure.bbox.height - box.y0) + 2)
    columns = slice(int(box.x0) - 2, int(box.x1) + 2)
    ink_reference = 255 - reference[rows, columns].mean(-1)
    ink_stamped = 255 - stamped[rows, columns].mean(-1)
    # The same amount of ink at the same place (centroids within a pixel).
    assert ink_stamped.sum() == pytest.approx(ink_reference.sum(), rel=0.25)
    grid = np.indices(ink_reference.shape)
    for axis in (0, 1):
        centre_reference = (grid[axis] * ink_reference).sum() / ink_reference.sum()
        centre_stamped = (grid[axis] * ink_stamped).sum() / ink_stamped.sum()
        assert abs(centre_reference - centre_stamped) < 1.5


def _full_strip(motions, columns: int) -> np.ndarray:
    """Return a strip drawn the slow way: a cell of three panes per frame, every artist drawn."""
    figure, outer = render._strip_layout(len(motions), columns, DPI)
    for row, motion in enumerate(motions):
        frames = np.unique(np.linspace(0, motion.num_frames - 1, columns).round().astype(int))
        scene = render._scene(motion, Skeleton.default(), frames)
        for column in range(frames.size):
            specs = render._strip_cell_specs(outer, row, column)
            cell = render._Cell(scene, *[figure.add_subplot(spec) for spec in specs])
            cell.show(column)
    render._finger_legend(figure, 0.15 * render._STRIP_FOOTER / figure.get_figheight())
    figure.canvas.draw()
    return np.asarray(figure.canvas.buffer_rgba())[..., :3].astype(float)


def test_strip_matches_every_cell_drawn_in_full(tmp_path) -> None:
    # Two rows, the second shorter than the strip (fewer columns), so panes move across rows too.
    motions = [demo_motion(num_frames=40), demo_motion(num_frames=4)]
    reference = _full_strip(motions, 6)
    out = render.render_strip(motions, tmp_path / "strip.png", dpi=DPI)
    with Image.open(out) as image:
        strip = np.asarray(image.convert("RGB"), dtype=float)
    assert strip.shape == reference.shape
    difference = np.abs(strip - reference).max(axis=-1)
    # As for animation frames: the clock's glyphs, marker snapping and crossings differ slightly,
    # and every column alike (the panes are drawn where each column's own would be).
    width = strip.shape[1] // 6
    for column in range(6):
        part = difference[:, column * width : (column + 1) * width]
        assert part.mean() < 0.6
        assert (part > 16).mean() < 0.008
        assert (part > 96).mean() < 0.003
    # The columns show different frames, so the comparison can fail.
    first, last = strip[:, :width], strip[:, 5 * width : 6 * width]
    assert np.abs(first - last).mean() > 10 * difference[:, :width].mean()
