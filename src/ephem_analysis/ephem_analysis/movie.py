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
from typing import Any

from ephem_core.errors import EphemError
from ephem_core.palette import KNOWLEDGE_RGB, TARGET_RGB, popcount

from ephem_analysis.legend import LEGEND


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
    suffix = out.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise MovieError(f"--movie {out}: the file must end in .gif (or .mp4, with ffmpeg)")
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise MovieError(f"--movie {out}: MP4 needs ffmpeg, which is not installed; write a .gif instead")
    if fps <= 0:
        raise MovieError(f"--movie-fps: must be > 0, got {fps}")

    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import animation
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    from ephem_analysis.view_model import load_bag

    meta, all_frames, _steps = load_bag(bag)
    frames = pick_frames(all_frames, max_frames)
    if not frames:
        raise MovieError(f"{bag}: the bag holds no /world/state message, nothing to draw")
    out.parent.mkdir(parents=True, exist_ok=True)

    arena = meta["arena"]
    w, h, z = arena["width"], arena["height"], arena["zone_size"]
    iterations = max(1, int(meta["iterations"]))
    total = max(1, int(meta["targets_total"]))

    fig_height, top, bottom = 5.8, 0.91, 0.25  # the bottom quarter holds the legend
    fig = Figure(figsize=(9.6, fig_height), dpi=dpi)
    fig.patch.set_facecolor("white")
    grid = fig.add_gridspec(2, 2, width_ratios=(1.0, 1.05), left=0.02, right=0.98, top=top, bottom=bottom,
                            wspace=0.18, hspace=0.45)
    ax = fig.add_subplot(grid[:, 0])
    ax_k = fig.add_subplot(grid[0, 1])
    ax_t = fig.add_subplot(grid[1, 1])

    pad = 0.03 * max(w, h)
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

    # Marker sizes in points^2, scaled to the arena's size on the figure.
    axis_points = fig_height * (top - bottom) * 72 * (w / (w + 2 * pad))
    per_metre = axis_points / max(w, h)
    robot_size = max(30.0, (2 * max(meta["robot_radius"], 0.15) * per_metre) ** 2 * 2.0)
    target_size = max(10.0, robot_size * 0.3)
    targets = ax.scatter([], [], s=target_size, marker="s", linewidths=0)
    rings = ax.scatter([], [], s=robot_size * 2.6, facecolors="none", linewidths=1.6)
    robots = ax.scatter([], [], s=robot_size, marker="o", zorder=3)
    learned = ax.scatter([], [], s=robot_size * 0.18, c="white", edgecolors="#333333", linewidths=0.6, zorder=4)
    passive = ax.scatter([], [], s=robot_size * 0.4, facecolors="none", edgecolors="white", linewidths=1.4, zorder=4)
    buffered = ax.scatter([], [], s=robot_size * 0.2, marker="s", c="white", edgecolors="#333333", linewidths=0.6,
                          zorder=4)
    carried = ax.scatter([], [], s=target_size, marker="s", edgecolors="#111111", linewidths=0.6, zorder=5)
    in_buffer = ax.scatter([], [], s=robot_size * 1.9, facecolors="none", edgecolors="#888888", linewidths=1.0,
                           linestyles="--", zorder=2)
    add_legend(fig)
    title = fig.text(0.02, 0.95, "", fontsize=11, ha="left", va="center")
    fig.text(0.98, 0.95, f"{meta['name']}  ({len(meta['robots'])} robots {meta['kinds']}, seed {meta['seed']})",
             fontsize=9, ha="right", va="center", color="#555555")

    xs = [f["step"] + 1 for f in all_frames]
    curves = []
    for axis, key, ymax, colour, label in ((ax_k, "knowledge_pct", 100.0, "#5e3c99", "Knowledge %"),
                                           (ax_t, "delivered", float(total), "#1b7a1b", "targets collected")):
        axis.set_xlim(0, iterations)
        axis.set_ylim(0, ymax * 1.04)
        axis.set_title(label, fontsize=10, loc="left")
        axis.grid(True, color="#dddddd", linewidth=0.6)
        axis.tick_params(labelsize=8)
        axis.set_xlabel("iterations", fontsize=8)
        line, = axis.plot([], [], color=colour, linewidth=1.8)
        dot, = axis.plot([], [], "o", color=colour, markersize=4)
        curves.append((key, line, dot))

    index_of = {id(f): i for i, f in enumerate(all_frames)}

    def how(r: list[Any], k: int) -> int:
        """r[7], r[8], r[9]: held colours learned by eavesdropping, from the buffer; the buffer (absent in older
        frames)."""
        return int(r[k]) if len(r) > k else 0
    import numpy as np

    def draw(frame: dict[str, Any]) -> None:
        free = frame["targets"]
        targets.set_offsets(np.array([[x, y] for x, y, _ in free]).reshape(-1, 2))
        targets.set_facecolor([TARGET_RGB[c] for _, _, c in free] or "none")
        pose = frame["robots"]
        xy = np.array([[r[0], r[1]] for r in pose]).reshape(-1, 2)
        robots.set_offsets(xy)
        robots.set_facecolor([KNOWLEDGE_RGB[popcount(r[3])] for r in pose])
        robots.set_edgecolor(["#111111" if r[3] & ~r[4] else "#777777" for r in pose])
        robots.set_linewidth([2.0 if r[3] & ~r[4] else 0.8 for r in pose])
        learned.set_offsets(np.array([[r[0], r[1]] for r in pose if r[4] & ~how(r, 7) & ~how(r, 8)]).reshape(-1, 2))
        passive.set_offsets(np.array([[r[0], r[1]] for r in pose if how(r, 7)]).reshape(-1, 2))
        buffered.set_offsets(np.array([[r[0], r[1]] for r in pose if how(r, 8)]).reshape(-1, 2))
        in_buffer.set_offsets(np.array([[r[0], r[1]] for r in pose if how(r, 9)]).reshape(-1, 2))
        asking = [r for r in pose if r[6]]
        rings.set_offsets(np.array([[r[0], r[1]] for r in asking]).reshape(-1, 2))
        rings.set_edgecolor([TARGET_RGB[(r[6] & -r[6]).bit_length() - 1] for r in asking] or "none")
        front = 0.32 * max(w, h) / 20 + meta["robot_radius"]
        loaded = [r for r in pose if r[5] != 255]
        carried.set_offsets(np.array([[r[0] + front * np.cos(r[2]), r[1] + front * np.sin(r[2])]
                                      for r in loaded]).reshape(-1, 2))
        carried.set_facecolor([TARGET_RGB[r[5]] for r in loaded] or "none")
        title.set_text(f"step {frame['step']:>6}    Knowledge {frame['knowledge_pct']:5.1f} %    "
                       f"targets {frame['delivered']}/{meta['targets_total']}")
        upto = index_of[id(frame)] + 1
        for key, line, dot in curves:
            ys = [f[key] for f in all_frames[:upto]]
            line.set_data(xs[:upto], ys)
            dot.set_data([xs[upto - 1]], [ys[-1]])

    writer = (animation.PillowWriter(fps=fps) if suffix == ".gif"
              else animation.FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"]))
    with writer.saving(fig, str(out), dpi=dpi):
        for number, frame in enumerate(frames, start=1):
            draw(frame)
            writer.grab_frame(facecolor="white")
            if progress is not None:
                progress(number, len(frames))
    if suffix == ".gif":
        _shrink_gif(out, fps)
    return MovieResult(out, len(frames), len(frames) / fps, out.stat().st_size)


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
