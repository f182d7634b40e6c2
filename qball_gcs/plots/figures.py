"""A flown mission -> a PNG that reads like the paper's Fig 1 and Fig 2: desired vs measured
pitch, north position, height, the four rotors' PWM, and (Fig 2) each rotor's 1 - w_i.

Desired values come from the trajectories the executor streamed (each valid from its start until
the next one starts, or until landing), so the plot shows what was asked and what the vehicle
did, on the vehicle's clock, as the paper plots it. Pitch is drawn in the paper's sign (theta,
positive nose down: x'' = g theta), the measured one converted from MAVLink's NED pitch through
core/frames.py. Limits are drawn as dotted lines; events (fault, detection, identification,
re-plan) as labelled vertical lines. Drawn on matplotlib's Agg canvas (no pyplot), so it works
headless and leaves a caller's matplotlib state alone.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from qball_gcs.core import frames
from qball_gcs.core.flatness import HEALTHY, feedforward_from_sample
from qball_gcs.core.params import VehicleParams
from qball_gcs.core.reference import Trajectory

_DESIRED = {"color": "tab:blue", "linestyle": "--", "linewidth": 1.4, "label": "desired"}
_PLANNED_PWM = {"linestyle": "--", "linewidth": 1.0, "alpha": 0.8}
_MEASURED = {"color": "tab:red", "linewidth": 1.0, "label": "measured"}
_LIMIT = {"color": "black", "linestyle": ":", "linewidth": 1.0}
_ROTOR_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red")
_LEAD_S = 1.5  # time shown before the first leg starts


@dataclass(frozen=True)
class Desired:
    """The streamed reference sampled on a time grid [vehicle s]: paper pitch, north, height,
    and each rotor's PWM the plan asks for (flatness and the inverse mixer, with each rotor's
    loss as known to the plan at that time)."""

    t_s: np.ndarray
    pitch_paper_deg: np.ndarray  # theta, positive nose down
    north_m: np.ndarray
    height_m: np.ndarray
    pwm: np.ndarray  # (n, 4), rotors 1..4


@dataclass(frozen=True)
class Marker:
    """A labelled moment on the vehicle clock, drawn as a vertical line on every panel."""

    t_s: float
    label: str
    colour: str = "grey"


@dataclass(frozen=True)
class FigureLimits:
    """What the plan had to respect, drawn as dotted lines (None: not drawn)."""

    theta_max_deg: float | None = None
    u_max: float | None = None


def desired_series(
    segments: Sequence[tuple[float, Trajectory]],
    params: VehicleParams,
    end_s: float | None,
    step_s: float = 0.02,
    losses: Sequence[tuple[float, tuple[float, ...]]] = (),
) -> Desired:
    """Sample each streamed trajectory from its start until the next one (or end_s) starts.
    `losses`: (vehicle time, w1..w4) the plans took into account from then on (a re-plan after
    an identified fault), in time order; healthy before the first."""
    t_out, pitch, north, height, pwm = [], [], [], [], []
    known = sorted(losses)
    for index, (t0, trajectory) in enumerate(segments):
        stop = segments[index + 1][0] if index + 1 < len(segments) else end_s
        if stop is None:
            stop = t0 + trajectory.settling_time_s
        for t in np.arange(t0, stop, step_s):
            sample = trajectory.at(t - t0)
            north_m, _, down_m = frames.ned_from_paper(*sample.position[:3])
            loss = next((w for t_from, w in reversed(known) if t_from <= t), HEALTHY)
            theta_rad, _, rotor_pwm = feedforward_from_sample(params, sample, tuple(loss))
            t_out.append(t)
            pitch.append(math.degrees(theta_rad))
            north.append(north_m)
            height.append(-down_m)
            pwm.append(rotor_pwm)
    columns = (t_out, pitch, north, height)
    return Desired(*(np.asarray(v, dtype=float) for v in columns),
                   pwm=np.asarray(pwm, dtype=float).reshape(-1, 4))  # fmt: skip


def measured_pitch_paper_deg(pitch_ned_rad: float) -> float:
    """MAVLink's pitch (positive nose up) in the paper's sign (positive nose down) [deg]."""
    _, theta, _ = frames.euler_paper_from_ned(0.0, pitch_ned_rad, 0.0)
    return math.degrees(theta)


def plot_flight(
    record,
    params: VehicleParams,
    path: Path,
    *,
    title: str = "",
    window_s: tuple[float, float] | None = None,
    limits: FigureLimits = FigureLimits(),
    markers: Sequence[Marker] = (),
    peak_note: str = "",
    extra_panels: Sequence[Callable] = (),
    losses: Sequence[tuple[float, tuple[float, ...]]] = (),
) -> Path:
    """Draw a FlightRecord (flight/record.py) to `path` on the vehicle clock.

    window_s (from, to) [vehicle s] crops the time axis (default: whole record). Each of
    `extra_panels` is called as panel(axes) to fill one more row. peak_note is written on the
    pitch panel (planned and flown peak). `losses` (vehicle time, w1..w4) are the rotor losses
    re-plans took into account, for the planned PWM (see desired_series).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    desired = desired_series(record.segments, params, record.landing_at_s, losses=losses)
    rows = 4 + len(extra_panels)
    figure = Figure(figsize=(9, 2.0 * rows + 0.8), constrained_layout=True)
    FigureCanvasAgg(figure)
    axes = figure.subplots(rows, 1, sharex=True)
    ax_pitch, ax_north, ax_height, ax_pwm = axes[:4]

    att = [(a.t_vehicle_s, measured_pitch_paper_deg(a.pitch_rad)) for a in record.attitudes]
    pos = [(p.t_vehicle_s, p.north_m, -p.down_m) for p in record.positions]
    _pair(ax_pitch, desired.t_s, desired.pitch_paper_deg, att, 1)
    if limits.theta_max_deg is not None:
        for sign in (1.0, -1.0):
            label = f"±theta_max {limits.theta_max_deg:g} deg" if sign > 0 else None
            ax_pitch.axhline(sign * limits.theta_max_deg, **_LIMIT, label=label)
    ax_pitch.set_ylabel("pitch theta [deg]\n(nose down +)")
    if peak_note:  # boxed at the top, clear of the -theta_max line and the legend
        ax_pitch.text(0.01, 0.95, peak_note, transform=ax_pitch.transAxes, fontsize="small",
                      va="top", bbox={"facecolor": "white", "alpha": 0.85, "linewidth": 0})
    _pair(ax_north, desired.t_s, desired.north_m, pos, 1)
    ax_north.set_ylabel("north [m]")
    _pair(ax_height, desired.t_s, desired.height_m, pos, 2)
    ax_height.set_ylabel("height [m]")
    _motor_panel(ax_pwm, record, params, limits.u_max, desired)

    for panel, ax in zip(extra_panels, axes[4:], strict=True):
        panel(ax)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper right", fontsize="small", ncol=3)
    # Events are close together (a detection follows its fault by tenths of a second): their
    # names go in one legend below the panels, each with its time, rather than on the lines.
    lines = [
        [ax.axvline(m.t_s, color=m.colour, linestyle="-.", linewidth=0.9) for ax in axes][0]
        for m in markers
    ]
    if markers:
        figure.legend(lines, [f"{m.label} ({m.t_s:.2f} s)" for m in markers],
                      loc="outside lower center", ncol=min(len(markers), 4),
                      fontsize="small")  # fmt: skip
    if window_s is not None:
        axes[-1].set_xlim(*window_s)
    axes[-1].set_xlabel("time [s] (vehicle clock)")
    if title:
        figure.suptitle(title)
    path = Path(path)
    figure.savefig(path, dpi=100)
    return path


def _motor_panel(ax, record, params: VehicleParams, u_max: float | None, desired) -> None:
    """Measured PWM (solid) against what the plan asks for through flatness (dashed)."""
    motors = [(m.t_vehicle_s, m.pwm_us) for m in record.motors if m.port == 0]
    for rotor in range(4) if len(desired.t_s) else ():
        ax.plot(desired.t_s, desired.pwm[:, rotor], color=_ROTOR_COLOURS[rotor], **_PLANNED_PWM,
                label="planned (flatness)" if rotor == 0 else None)  # fmt: skip
    if not motors:
        _no_data(ax)
    else:
        t = np.array([row[0] for row in motors])
        for rotor in range(4):
            pwm = [params.us_to_pwm(p[rotor]) if rotor < len(p) else math.nan for _, p in motors]
            ax.plot(t, pwm, color=_ROTOR_COLOURS[rotor], linewidth=0.8, label=f"u{rotor + 1}")
    if u_max is not None:
        ax.axhline(u_max, **_LIMIT, label=f"u_max {u_max:g}")
    ax.set_ylabel("motor PWM [-]\n(SERVO_OUTPUT_RAW)")


def _pair(ax, t_desired, desired, measured_rows, column: int) -> None:
    if len(t_desired):
        ax.plot(t_desired, desired, **_DESIRED)
    if measured_rows:
        ax.plot([r[0] for r in measured_rows], [r[column] for r in measured_rows], **_MEASURED)
    if not len(t_desired) and not measured_rows:
        _no_data(ax)


def _no_data(ax) -> None:
    ax.text(0.5, 0.5, "no data", ha="center", va="center", transform=ax.transAxes)


def leg_window(first_leg_start_s: float, landing_at_s: float | None, end_s: float) -> tuple:
    """From just before the first leg to the landing (the idle hover before it is not shown)."""
    stop = landing_at_s if landing_at_s is not None else end_s
    return first_leg_start_s - _LEAD_S, max(stop, first_leg_start_s + 1.0)


def effectiveness_panels(
    trace, end_s: float | None = None, isolated: tuple[int, float] | None = None
) -> list[Callable]:
    """One panel of 1 - w_i per rotor, as the paper's Fig 2(b), from FaultPipeline.estimates().

    The trace is cut at end_s (the landing): after it the estimator restarts from its prior,
    which would look as if the rotor had recovered. `isolated` (rotor, vehicle time of its
    alarm): from then on the estimator holds the other rotors healthy (one fault at a time, the
    paper's hypothesis), and their panels say so rather than go flat at 1 without a word."""
    keep = np.ones(len(trace.t_vehicle_s), dtype=bool)
    if end_s is not None:
        keep = trace.t_vehicle_s <= end_s
    t, w, sigma = trace.t_vehicle_s[keep], trace.w[keep], trace.sigma[keep]

    def panel(rotor: int) -> Callable:
        def draw(ax) -> None:
            effectiveness = 1.0 - w[:, rotor]
            ax.plot(t, effectiveness, color=_ROTOR_COLOURS[rotor], label=f"1 - w{rotor + 1}")
            ax.fill_between(t, effectiveness - 2 * sigma[:, rotor],
                            effectiveness + 2 * sigma[:, rotor], color=_ROTOR_COLOURS[rotor],
                            alpha=0.2, linewidth=0, label="±2 sigma")  # fmt: skip
            ax.set_ylim(0.0, 1.2)
            ax.set_ylabel(f"rotor {rotor + 1}\n1 - w{rotor + 1} (UKF)")
            if isolated is not None and isolated[0] != rotor + 1:
                ax.text(0.99, 0.08, f"held at 1 from {isolated[1]:.2f} s: the alarm on rotor "
                        f"{isolated[0]} is taken as the one fault", transform=ax.transAxes,
                        ha="right", fontsize="small", color="grey")  # fmt: skip

        return draw

    return [panel(rotor) for rotor in range(4)]
