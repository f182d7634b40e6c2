"""Telemetry samples -> a PNG: local position, attitude and motor outputs against log time.

Drawn with matplotlib's Agg canvas directly (no pyplot, no global backend switch), so it works
headless and leaves a caller's matplotlib state alone.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path

from qball_gcs.core.decimate import DecimatedSeries
from qball_gcs.core.telemetry import (
    AttitudeSample,
    MotorOutputSample,
    PositionSample,
    TelemetrySample,
)

_MAX_OUTPUTS_DRAWN = 8
PLOT_POINTS = 20_000  # per panel; a longer log is drawn from evenly spaced samples


def plot_telemetry(
    samples: Iterable[tuple[float, TelemetrySample]],
    path: Path,
    t0_s: float,
    title: str = "",
    estimates=None,
) -> None:
    """Three panels sharing the time axis [s since the log's first record], and a fourth with
    the rotor loss estimates w_i when `estimates` = (t_log_s (n,), w (n, 4), sigma (n, 4))."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    # a log of any length: evenly decimated to what a figure can show
    position, attitude, motors = (DecimatedSeries(PLOT_POINTS) for _ in range(3))
    for t_log_s, sample in samples:
        t = t_log_s - t0_s
        if isinstance(sample, PositionSample):
            position.append((t, sample.north_m, sample.east_m, sample.down_m))
        elif isinstance(sample, AttitudeSample):
            attitude.append(
                (t, *(math.degrees(a) for a in (sample.roll_rad, sample.pitch_rad, sample.yaw_rad)))
            )
        elif isinstance(sample, MotorOutputSample) and sample.port == 0:
            motors.append((t, sample.pwm_us[:_MAX_OUTPUTS_DRAWN]))

    panels = 3 if estimates is None else 4
    figure = Figure(figsize=(10, 8 + 2 * (panels - 3)), constrained_layout=True)
    FigureCanvasAgg(figure)
    axes = figure.subplots(panels, 1, sharex=True)
    ax_pos, ax_att, ax_pwm = axes[:3]
    _lines(ax_pos, position, ["north", "east", "down"], "position NED [m]")
    _lines(ax_att, attitude, ["roll", "pitch", "yaw"], "attitude [deg]")
    count = max((len(p) for _, p in motors), default=0)
    used = [i for i in range(count) if any(i < len(p) and p[i] for _, p in motors)]
    rows = [(t, *(p[i] if i < len(p) else math.nan for i in used)) for t, p in motors]
    _lines(ax_pwm, rows, [f"out {i + 1}" for i in used], "motor outputs [us]")
    if estimates is not None:
        t_log_s, w, sigma = estimates
        ax_w = axes[3]
        for i in range(4):
            t_rel = t_log_s - t0_s
            line = ax_w.plot(t_rel, w[:, i], label=f"w{i + 1}", linewidth=0.8)[0]
            ax_w.fill_between(
                t_rel,
                w[:, i] - sigma[:, i],
                w[:, i] + sigma[:, i],
                color=line.get_color(),
                alpha=0.15,
            )
        ax_w.set_ylabel("rotor loss w_i (model rotors)")
        ax_w.set_ylim(-0.05, 1.05)
        ax_w.grid(True, alpha=0.3)
        ax_w.legend(loc="upper right", fontsize="small")
    axes[-1].set_xlabel("time since log start [s]")
    if title:
        figure.suptitle(title)
    figure.savefig(Path(path), dpi=100)


def _lines(axes, rows, labels, ylabel) -> None:
    axes.set_ylabel(ylabel)
    axes.grid(True, alpha=0.3)
    if not rows or not labels:
        axes.text(0.5, 0.5, "not in this log", ha="center", va="center", transform=axes.transAxes)
        return
    columns = list(zip(*rows, strict=True))
    for label, values in zip(labels, columns[1:], strict=True):
        axes.plot(columns[0], values, label=label, linewidth=0.8)
    axes.legend(loc="upper right", fontsize="small")
