"""A live footfall strip chart for videos: the episode's footfall diagram, frame by frame.

:class:`FootfallPanel` draws, for one recorded episode, an image per sample: a row per leg (LF on
top, as the tables are read) over a window of the last ``window_s`` seconds up to the sample
("now", the red cursor), and ``ahead_s`` beyond it:

* black bars: stance on the debounced contacts (what the fidelity metric counts); light grey
  under them: the raw touch sensor;
* dotted blue lines: the CPG's cycle starts (the oscillator passing phase 0);
* red triangles: where the gait table puts each leg's touchdown, one per cycle, counted from LF's
  mean touchdown phase (as :func:`cpg_env.viz.plots.gait_diagram` draws them): in an entrained gait
  every black bar starts under a triangle;
* the title: who drove the robot (``agent``, e.g. :func:`cpg_env.lab.baselines.agent_title`'s
  "hand-tuned CPG (generator cpg)" or "trained policy pretrained:trot"), then gait, frequency and
  the episode's verdict (entrained or not, by :func:`cpg_env.lab.metrics.footfall_fidelity` after
  the warm-up), and ✓ / ✗ per leg.

The static parts (axes, labels, legend) are drawn once with matplotlib's Agg backend; each frame
only copies that background and paints the bars and marks into it with numpy, so a frame costs
well under a millisecond.
"""

from __future__ import annotations

import math

import numpy as np

from cpg_env.core.extras import require
from cpg_env.lab.metrics import DEFAULT_CONTACT_DEBOUNCE_S, LEGS, EpisodeTrace, footfall_marks
from cpg_env.lab.rollout import RolloutExtras, default_warmup_s

STANCE_RGB = (20, 20, 20)
RAW_RGB = (175, 175, 175)
CYCLE_RGB = (40, 110, 190)
TARGET_RGB = (215, 40, 30)
CURSOR_RGB = (200, 30, 30)


class FootfallPanel:
    """Per-sample footfall strip-chart images (``height`` x ``width`` x 3, uint8) of one episode."""

    def __init__(
        self,
        trace: EpisodeTrace,
        extras: RolloutExtras,
        width: int,
        height: int,
        *,
        window_s: float = 3.0,
        ahead_s: float = 1.0,
        contact_debounce_s: float = DEFAULT_CONTACT_DEBOUNCE_S,
        warmup_s: float | None = None,
        agent: str | None = None,
    ) -> None:
        if width < 16 or height < 16:
            raise ValueError(f"the panel needs at least 16 x 16 pixels, got {width} x {height}")
        if not (window_s > 0 and ahead_s >= 0):
            raise ValueError(f"need window_s > 0 and ahead_s >= 0, got {window_s} and {ahead_s}")
        self.width, self.height = int(width), int(height)
        self.agent = agent
        self.window_s, self.ahead_s = float(window_s), float(ahead_s)
        t = np.asarray(trace.t_s, dtype=float)
        self.t_s, self.dt = t, float(extras.control_dt_s)
        self.raw = np.asarray(trace.contacts, dtype=bool)
        target = [extras.gait_table[leg] for leg in LEGS]
        warmup = default_warmup_s(float(t[-1] - t[0])) if warmup_s is None else float(warmup_s)
        marks = footfall_marks(trace, target, self.dt, warmup, contact_debounce_s)
        self.stance, self.fidelity = marks.stance, marks.fidelity
        self.cycle_starts, self.targets = marks.cycle_starts, marks.table_touchdowns
        self.background = self._draw_background(extras)

    # --- per frame --------------------------------------------------------------------------

    def draw(self, sample: int) -> np.ndarray:
        """The panel at trace sample ``sample`` (its time is "now")."""
        sample = int(np.clip(sample, 0, len(self.t_s) - 1))
        now = float(self.t_s[sample])
        image = self.background.copy()
        times = now + self._column_rel_s
        index = np.rint((times - self.t_s[0]) / self.dt).astype(int)
        past = (index >= 0) & (index <= sample)
        index = np.clip(index, 0, len(self.t_s) - 1)
        cols = self._columns
        for leg in range(len(LEGS)):
            for contacts, (r0, r1), rgb in (
                (self.raw, self._raw_rows[leg], RAW_RGB),
                (self.stance, self._stance_rows[leg], STANCE_RGB),
            ):
                on = cols[past & contacts[index, leg]]
                image[r0:r1, on] = rgb
        start, end = now - self.window_s, now + self.ahead_s
        for c in self.cycle_starts[(self.cycle_starts >= start) & (self.cycle_starts <= end)]:
            image[self._dotted_rows, self._column_of(c - now)] = CYCLE_RGB
        for leg, due in enumerate(self.targets):
            for c in due[(due >= start) & (due <= end)]:
                self._triangle(image, self._column_of(c - now), self._tick_rows[leg])
        cursor = self._column_of(0.0)
        image[self._plot_rows[0] : self._plot_rows[1], max(cursor - 1, 0) : cursor + 1] = CURSOR_RGB
        return image

    # --- setup ------------------------------------------------------------------------------

    def _title(self, extras: RolloutExtras) -> str:
        """The gait's line of the title: gait, rhythm and verdict (the agent's line is above it)."""
        if extras.generator is None or not math.isfinite(extras.frequency_hz):
            return f"{extras.gait}: no CPG (direct hip targets)"
        if self.fidelity is None:
            verdict = "too short to score"
        else:
            verdict = "entrained" if self.fidelity.entrained else "NOT entrained"
        return f"{extras.gait}, {extras.frequency_hz:.2f} Hz: {verdict}"

    def _draw_background(self, extras: RolloutExtras) -> np.ndarray:
        w, h, dpi = self.width, self.height, 100.0
        # matplotlib (the viz extra) only here, so that importing the video module needs none
        figure = require("matplotlib.figure", extra="viz", needed_by="the footfall panel")
        backend = require("matplotlib.backends.backend_agg", extra="viz", needed_by="the footfall panel")
        fig = figure.Figure(figsize=(w / dpi, h / dpi), dpi=dpi, facecolor="white")
        canvas = backend.FigureCanvasAgg(fig)
        font = float(np.clip(h / 36.0, 4.0, 10.0))
        ax = fig.add_axes((0.16, 0.2, 0.8, 0.66 if self.agent is None else 0.6))  # room for a 2-line title
        n = len(LEGS)
        ax.set_xlim(-self.window_s, self.ahead_s)
        ax.set_ylim(-0.6, n - 0.4)
        if self.ahead_s > 0:
            ax.axvspan(0.0, self.ahead_s, color="0.94", lw=0)
        labels = []
        for leg in LEGS:
            mark = ""
            if self.fidelity is not None:
                mark = " ✓" if self.fidelity.leg_entrained[LEGS.index(leg)] else " ✗"
            labels.append(leg + mark)
        ax.set_yticks(range(n), list(reversed(labels)), fontsize=font)
        ticks = np.arange(-math.floor(self.window_s), math.floor(self.ahead_s) + 1)
        ax.set_xticks(ticks, [("now" if v == 0 else f"{v:+d} s") for v in ticks.astype(int)], fontsize=font)
        ax.tick_params(length=2, pad=1)
        ax.set_title(self._title(extras), fontsize=font * 1.1, pad=2)
        if self.agent is not None:
            line = fig.text(0.5, 0.995, self.agent, ha="center", va="top", fontsize=font * 1.1)
            # a run's folder name can be long: shrink the line to the panel's width, never clip it
            width_px = line.get_window_extent(canvas.get_renderer()).width
            if width_px > 0.98 * w:
                line.set_fontsize(font * 1.1 * 0.98 * w / width_px)
        fig.text(
            0.5,
            0.02,
            "black: stance  grey: raw contact  red ▼: table's touchdown  blue: CPG cycle",
            ha="center",
            va="bottom",
            fontsize=font * 0.8,
        )
        canvas.draw()
        image = np.asarray(canvas.buffer_rgba())[:, :, :3].copy()
        if image.shape[:2] != (h, w):  # (Agg rounds the figure size to whole pixels)
            image = np.pad(image, ((0, max(h - image.shape[0], 0)), (0, max(w - image.shape[1], 0)), (0, 0)))
            image = np.ascontiguousarray(image[:h, :w])
            image[image.sum(axis=2) == 0] = 255
        # pixel geometry of the plot area (display coordinates have their origin at the bottom)
        x0, y0, x1, y1 = (float(v) for v in ax.get_window_extent().extents)
        c0, c1 = math.ceil(x0) + 1, math.floor(x1) - 1
        self._columns = np.arange(c0, c1)
        span = self.window_s + self.ahead_s
        self._column_rel_s = -self.window_s + (self._columns + 0.5 - x0) / (x1 - x0) * span
        self._x0, self._x1, self._span = x0, x1, span
        top, bottom = h - math.floor(y1) + 1, h - math.ceil(y0) - 1
        self._plot_rows = (top, bottom)
        self._dotted_rows = np.arange(top, bottom)[(np.arange(top, bottom) // 2) % 2 == 0]

        def rows(y: float, half: float) -> tuple[int, int]:
            (_, a), (_, b) = ax.transData.transform([(0.0, y + half), (0.0, y - half)])
            r0, r1 = round(h - float(a)), round(h - float(b))
            return r0, max(r1, r0 + 1)

        self._stance_rows, self._raw_rows, self._tick_rows = [], [], []
        for leg in range(n):
            y = n - 1 - leg  # LF on top
            self._stance_rows.append(rows(y, 0.3))
            self._raw_rows.append(rows(y, 0.08))
            self._tick_rows.append(rows(y + 0.42, 0.08))
        return image

    def _column_of(self, rel_s: float) -> int:
        x = self._x0 + (rel_s + self.window_s) / self._span * (self._x1 - self._x0)
        return int(np.clip(round(x), self._columns[0], self._columns[-1]))

    def _triangle(self, image: np.ndarray, col: int, rows: tuple[int, int]) -> None:
        """A small red downward triangle whose tip points at the leg's row, centred on ``col``."""
        r0, r1 = rows
        height = max(r1 - r0, 2)
        for k in range(height):
            half = round((height - 1 - k) * 0.6)
            a, b = max(col - half, self._columns[0]), min(col + half + 1, self._columns[-1] + 1)
            image[r0 + k, a:b] = TARGET_RGB


__all__ = ["FootfallPanel"]
