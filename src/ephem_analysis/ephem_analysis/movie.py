"""Render a bag to an animated GIF (or MP4 when ffmpeg is installed): the arena with the curves beside it.

    analyze --movie docs/viewer/demo.gif runs/movie/demo_trial00

One frame per ``/world/state`` of the bag (every ``state_period``
iterations), drawn from the same frames as the web viewer
(:mod:`ephem_analysis.view_model`): zones, free targets, robots coloured by
the number of colours they know (thick rim: innate knowledge, white dot: a
subtree learned by asking, white ring: learned by eavesdropping (eu), white
square: grafted from the buffer (ebu), dashed grey ring: subtrees in the
buffer, ring: an open query, square: the carried target), and Knowledge% and
targets collected against iterations, growing as the movie plays. Under them
the web view's legend (:mod:`ephem_analysis.legend`, the same text). Uses matplotlib's animation writers (``PillowWriter`` for GIF,
``FFMpegWriter`` for MP4) on a plain Agg figure, so no display is needed.
"""

from __future__ import annotations

import shutil
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ephem_core.errors import EphemError
from ephem_core.palette import KNOWLEDGE_RGB, TARGET_RGB, popcount

from ephem_analysis.legend import LEGEND

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.collections import PathCollection
    from matplotlib.lines import Line2D


class MovieError(EphemError):
    """The movie cannot be made (bad output name, no frames, no ffmpeg for MP4)."""


@dataclass
class MovieResult:
    path: Path
    frames: int
    seconds: float  # length of the movie
    bytes: int


def pick_frames(frames: Sequence[dict[str, Any]], max_frames: int | None) -> list[dict[str, Any]]:
    """At most ``max_frames`` frames, evenly spread, always keeping the first and the last."""
    frames = list(frames)
    if max_frames is None or len(frames) <= max_frames:
        return frames
    if max_frames < 2:
        return frames[-1:]
    last = len(frames) - 1
    picks = sorted({round(k * last / (max_frames - 1)) for k in range(max_frames)})
    return [frames[i] for i in picks]


def render_movie(
    bag: str | Path,
    out: str | Path,
    fps: float = 10.0,
    max_frames: int | None = None,
    dpi: int = 80,
    progress: Callable[[int, int], None] | None = None,
) -> MovieResult:
    """Render ``bag`` to ``out`` (``.gif``, or ``.mp4`` with ffmpeg); see the module doc."""
    out = Path(out)
    suffix = _checked_output(out, fps)

    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import animation

    from ephem_analysis.view_model import load_bag

    meta, all_frames, _steps = load_bag(bag)
    frames = pick_frames(all_frames, max_frames)
    if not frames:
        raise MovieError(f"{bag}: the bag holds no /world/state message, nothing to draw")
    out.parent.mkdir(parents=True, exist_ok=True)
    movie = _MovieFigure(meta, all_frames, dpi)
    # matplotlib's stubs say int, but both writers take any positive rate (1000 / fps ms a frame; ffmpeg's -framerate)
    writer = (animation.PillowWriter(fps=fps) if suffix == ".gif"  # type: ignore[arg-type]
              else animation.FFMpegWriter(fps=fps, codec="libx264",  # type: ignore[arg-type]
                                          extra_args=["-pix_fmt", "yuv420p"]))
    with writer.saving(movie.fig, str(out), dpi=dpi):
        for number, frame in enumerate(frames, start=1):
            movie.draw(frame)
            writer.grab_frame(facecolor="white")
            if progress is not None:
                progress(number, len(frames))
    if suffix == ".gif":
        _shrink_gif(out, fps)
    return MovieResult(out, len(frames), len(frames) / fps, out.stat().st_size)


def _checked_output(out: Path, fps: float) -> str:
    """The movie's suffix (``.gif`` or ``.mp4``), once the output name, ffmpeg and ``fps`` allow it."""
    suffix = out.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise MovieError(f"--movie {out}: the file must end in .gif (or .mp4, with ffmpeg)")
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise MovieError(f"--movie {out}: MP4 needs ffmpeg, which is not installed; write a .gif instead")
    if fps <= 0:
        raise MovieError(f"--movie-fps: must be > 0, got {fps}")
    return suffix


class _MovieFigure:
    """The movie's figure: the arena on the left, Knowledge% and targets collected on the right, the legend
    below; :meth:`draw` shows one frame of ``frames`` (the curves grow up to it)."""

    HEIGHT, TOP, BOTTOM = 5.8, 0.91, 0.25  # inches; the bottom quarter holds the legend

    def __init__(self, meta: dict[str, Any], frames: list[dict[str, Any]], dpi: int):
        from matplotlib.figure import Figure

        self.meta = meta
        self.frames = frames
        self.index_of = {id(f): i for i, f in enumerate(frames)}
        self.xs = [f["step"] + 1 for f in frames]
        arena = meta["arena"]
        w, h = arena["width"], arena["height"]
        self.fig = Figure(figsize=(9.6, self.HEIGHT), dpi=dpi)
        self.fig.patch.set_facecolor("white")
        grid = self.fig.add_gridspec(2, 2, width_ratios=(1.0, 1.05), left=0.02, right=0.98, top=self.TOP,
                                     bottom=self.BOTTOM, wspace=0.18, hspace=0.45)
        ax = self.fig.add_subplot(grid[:, 0])
        ax_k = self.fig.add_subplot(grid[0, 1])
        ax_t = self.fig.add_subplot(grid[1, 1])
        pad = 0.03 * max(w, h)
        _draw_arena(ax, w, h, arena["zone_size"], pad)
        # Marker sizes in points^2, scaled to the arena's size on the figure.
        axis_points = self.HEIGHT * (self.TOP - self.BOTTOM) * 72 * (w / (w + 2 * pad))
        per_metre = axis_points / max(w, h)
        robot_size = max(30.0, (2 * max(meta["robot_radius"], 0.15) * per_metre) ** 2 * 2.0)
        self.marks = _Marks.on(ax, robot_size, max(10.0, robot_size * 0.3))
        self.front = 0.32 * max(w, h) / 20 + meta["robot_radius"]  # where a robot holds its target
        add_legend(self.fig)
        self.title = self.fig.text(0.02, 0.95, "", fontsize=11, ha="left", va="center")
        self.fig.text(0.98, 0.95, f"{meta['name']}  ({len(meta['robots'])} robots {meta['kinds']}, "
                      f"seed {meta['seed']})", fontsize=9, ha="right", va="center", color="#555555")
        iterations = max(1, int(meta["iterations"]))
        total = max(1, int(meta["targets_total"]))
        self.curves = [_curve(ax_k, "knowledge_pct", iterations, 100.0, "#5e3c99", "Knowledge %"),
                       _curve(ax_t, "delivered", iterations, float(total), "#1b7a1b", "targets collected")]

    def draw(self, frame: dict[str, Any]) -> None:
        self.marks.draw(frame, self.front)
        self.title.set_text(f"step {frame['step']:>6}    Knowledge {frame['knowledge_pct']:5.1f} %    "
                            f"targets {frame['delivered']}/{self.meta['targets_total']}")
        upto = self.index_of[id(frame)] + 1
        for key, line, dot in self.curves:
            ys = [f[key] for f in self.frames[:upto]]
            line.set_data(self.xs[:upto], ys)
            dot.set_data([self.xs[upto - 1]], [ys[-1]])


def _draw_arena(ax: Axes, w: float, h: float, z: float, pad: float) -> None:
    """The arena's border and its four coloured zones (``z`` metres square, one in each corner)."""
    from matplotlib.patches import Rectangle

    ax.set_xlim(-pad, w + pad)
    ax.set_ylim(-pad, h + pad)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    for spine in ax.spines.values():
        spine.set_visible(False)
    for colour in range(4):
        x0 = w - z if colour in (1, 2) else 0.0
        y0 = h - z if colour in (2, 3) else 0.0
        ax.add_patch(Rectangle((x0, y0), z, z, facecolor=(*TARGET_RGB[colour], 0.22),
                               edgecolor=TARGET_RGB[colour], linewidth=1.2))
    ax.add_patch(Rectangle((0, 0), w, h, fill=False, edgecolor="#222222", linewidth=1.6))


def _curve(axis: Axes, key: str, iterations: int, ymax: float, colour: str,
           label: str) -> tuple[str, Line2D, Line2D]:
    """An empty curve of the frames' ``key`` against iterations: (key, its line, the dot at its end)."""
    axis.set_xlim(0, iterations)
    axis.set_ylim(0, ymax * 1.04)
    axis.set_title(label, fontsize=10, loc="left")
    axis.grid(True, color="#dddddd", linewidth=0.6)
    axis.tick_params(labelsize=8)
    axis.set_xlabel("iterations", fontsize=8)
    line, = axis.plot([], [], color=colour, linewidth=1.8)
    dot, = axis.plot([], [], "o", color=colour, markersize=4)
    return key, line, dot


def _held_by(robot: list[Any], k: int) -> int:
    """robot[7], robot[8], robot[9]: held colours learned by eavesdropping, from the buffer; the buffer (absent
    in older frames)."""
    return int(robot[k]) if len(robot) > k else 0


@dataclass
class _Marks:
    """The arena's markers, one scatter per meaning (the module doc lists them)."""

    targets: PathCollection
    rings: PathCollection
    robots: PathCollection
    learned: PathCollection
    passive: PathCollection
    buffered: PathCollection
    carried: PathCollection
    in_buffer: PathCollection

    @classmethod
    def on(cls, ax: Axes, robot_size: float, target_size: float) -> _Marks:
        """Empty markers on ``ax``, sized in points^2 (drawn in this order: it breaks ties of zorder)."""
        return cls(
            targets=ax.scatter([], [], s=target_size, marker="s", linewidths=0),
            rings=ax.scatter([], [], s=robot_size * 2.6, facecolors="none", linewidths=1.6),
            robots=ax.scatter([], [], s=robot_size, marker="o", zorder=3),
            learned=ax.scatter([], [], s=robot_size * 0.18, c="white", edgecolors="#333333", linewidths=0.6,
                               zorder=4),
            passive=ax.scatter([], [], s=robot_size * 0.4, facecolors="none", edgecolors="white", linewidths=1.4,
                               zorder=4),
            buffered=ax.scatter([], [], s=robot_size * 0.2, marker="s", c="white", edgecolors="#333333",
                                linewidths=0.6, zorder=4),
            carried=ax.scatter([], [], s=target_size, marker="s", edgecolors="#111111", linewidths=0.6, zorder=5),
            in_buffer=ax.scatter([], [], s=robot_size * 1.9, facecolors="none", edgecolors="#888888",
                                 linewidths=1.0, linestyles="--", zorder=2),
        )

    def draw(self, frame: dict[str, Any], front: float) -> None:
        """Move the markers to ``frame``; a carried target sits ``front`` metres ahead of its robot."""
        import numpy as np

        def at(robots: list[list[Any]]) -> Any:
            return np.array([[r[0], r[1]] for r in robots]).reshape(-1, 2)

        free = frame["targets"]
        self.targets.set_offsets(np.array([[x, y] for x, y, _ in free]).reshape(-1, 2))
        self.targets.set_facecolor([TARGET_RGB[c] for _, _, c in free] or "none")
        pose = frame["robots"]
        self.robots.set_offsets(at(pose))
        self.robots.set_facecolor([KNOWLEDGE_RGB[popcount(r[3])] for r in pose])
        self.robots.set_edgecolor(["#111111" if r[3] & ~r[4] else "#777777" for r in pose])
        self.robots.set_linewidth([2.0 if r[3] & ~r[4] else 0.8 for r in pose])
        self.learned.set_offsets(at([r for r in pose if r[4] & ~_held_by(r, 7) & ~_held_by(r, 8)]))
        self.passive.set_offsets(at([r for r in pose if _held_by(r, 7)]))
        self.buffered.set_offsets(at([r for r in pose if _held_by(r, 8)]))
        self.in_buffer.set_offsets(at([r for r in pose if _held_by(r, 9)]))
        asking = [r for r in pose if r[6]]
        self.rings.set_offsets(at(asking))
        self.rings.set_edgecolor([TARGET_RGB[(r[6] & -r[6]).bit_length() - 1] for r in asking] or "none")
        loaded = [r for r in pose if r[5] != 255]
        self.carried.set_offsets(np.array([[r[0] + front * np.cos(r[2]), r[1] + front * np.sin(r[2])]
                                           for r in loaded]).reshape(-1, 2))
        self.carried.set_facecolor([TARGET_RGB[r[5]] for r in loaded] or "none")


def add_legend(fig: Any) -> list[str]:
    """Draw the web view's legend at the bottom of ``fig``; the texts drawn (for the tests)."""
    import textwrap

    from matplotlib.lines import Line2D

    robots = [Line2D([], [], ls="", marker="o", ms=7, mfc=KNOWLEDGE_RGB[k], mec="#777777") for k in range(5)]
    zones = [Line2D([], [], ls="", marker="s", ms=7, mfc=TARGET_RGB[c], mec="none") for c in range(4)]
    fig.legend(robots, [str(k) for k in range(5)], title=LEGEND["robots"], loc="lower left", ncol=5,
               bbox_to_anchor=(0.02, 0.075), fontsize=7, title_fontsize=8, frameon=False, handletextpad=0.2)
    fig.legend(zones, LEGEND["target_names"], title=LEGEND["targets"], loc="lower right", ncol=4,
               bbox_to_anchor=(0.98, 0.075), fontsize=7, title_fontsize=8, frameon=False, handletextpad=0.2)
    marks = "\n".join(textwrap.wrap(" · ".join(LEGEND["marks"]), width=150))
    fig.text(0.02, 0.015, marks, fontsize=7, ha="left", va="bottom", color="#333333")
    return [LEGEND["robots"], LEGEND["targets"], *LEGEND["target_names"], marks]


def _shrink_gif(path: Path, fps: float) -> None:
    """Re-save with one shared 64-colour palette and frame differencing: a fraction of the size."""
    from PIL import Image, ImageSequence

    with Image.open(path) as gif:
        frames = [f.convert("RGB") for f in ImageSequence.Iterator(gif)]
    if not frames:
        return
    # A palette from a few frames spread over the movie (the first has no curves yet).
    sample = [frames[i] for i in sorted({0, len(frames) // 2, len(frames) - 1})]
    strip = Image.new("RGB", (frames[0].width, frames[0].height * len(sample)))
    for k, f in enumerate(sample):
        strip.paste(f, (0, k * frames[0].height))
    palette = strip.quantize(colors=64, method=Image.Quantize.MEDIANCUT)
    quantized = [f.quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    quantized[0].save(path, save_all=True, append_images=quantized[1:], duration=round(1000 / fps), loop=0,
                      optimize=True, disposal=1)


def stderr_progress(label: str) -> Callable[[int, int], None]:
    state = {"last": 0.0}

    def report(done: int, total: int) -> None:
        now = time.monotonic()
        if done == total or now - state["last"] >= 2.0:
            state["last"] = now
            print(f"[analyze] {label} {done}/{total} frames", file=sys.stderr, flush=True)

    return report
