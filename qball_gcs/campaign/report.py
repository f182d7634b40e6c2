"""The campaign report in --out: report.md and the PNGs it shows.

Figures: detection delay per rotor, the confusion matrix of true against detected rotor, w_hat
error against w, mission outcomes, and the ROC over the monitor's threshold (roc.py, re-scored
from the stored statistics) with false alarms per flight hour beside it. Drawn on matplotlib's
Agg canvas (no pyplot), headless.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np

from qball_gcs.campaign.roc import RocCurve
from qball_gcs.campaign.score import FlightScore, confusion

_ROTOR_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red")
# What each summary figure (score.summary, `--json`) is, with its unit, for report.md's table.
_FIGURES = {
    "flights": "flights in the table",
    "failed": "flights that raised or killed their workers",
    "flight_hours": "simulated flight time [h]",
    "with_fault": "faults that struck while diagnosis ran",
    "detected": "faults detected (first alarm at or after the onset)",
    "isolated": "faults isolated to the faulty rotor",
    "identified": "faults whose loss w was identified",
    "median_delay_s": "detection delay, median [s]",
    "p95_delay_s": "detection delay, 95th percentile [s]",
    "w_error_median_abs": "identification error abs(w_hat - w), median",
    "w_error_p95_abs": "identification error abs(w_hat - w), 95th percentile",
    "false_alarms": "false alarms (before the onset, or with no fault)",
    "healthy_monitored_hours": "healthy flight time diagnosis watched [h]",
    "false_alarms_per_hour": "false alarms per healthy monitored hour [1/h]",
    "model_mismatch": "flights where several rotors alarmed at once (model mismatch)",
    "fdd_not_applicable": "flights where diagnosis found the model does not fit",
    "outcomes": "mission outcomes (flights)",
}
_ROC_TEXT = (
    "How to read the ROC: each point is one CUSUM threshold h of the fault monitor (the area a "
    "rotor's estimated loss must build up over its allowance, in w s). Going up and to the "
    "right along the curve, h falls: more faults are found, and more healthy flights (or "
    "flights before their onset) raise an alarm. A curve that climbs to the top at once and "
    "then runs along it means the faults stand well clear of the healthy flights' noise; the "
    "red dot is the threshold these flights were flown with, and the right-hand panel gives the "
    "false alarms per healthy flight hour at each h. The ROC is re-scored from each flight's "
    "stored CUSUM maxima: exact for every threshold up to the first alarm; after the flown "
    "alarm the vehicle held and re-planned, and later crossings are those of the flight as flown."
)
_LABELS = ["none", "1", "2", "3", "4"]


def _figure(width=7.0, height=4.0, cols=1):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), constrained_layout=True)
    FigureCanvasAgg(figure)
    return figure, figure.subplots(1, cols)


def _save(figure, path: Path) -> str:
    figure.savefig(path, dpi=90)
    return path.name


def plot_delays(scores: list[FlightScore], path: Path) -> str:
    figure, ax = _figure()
    delays = [s.delay_s for s in scores if s.delay_s is not None]
    bins = np.linspace(0.0, max(delays) * 1.05, 25) if delays else 10
    for rotor in range(1, 5):
        mine = [s.delay_s for s in scores if s.true_rotor == rotor and s.delay_s is not None]
        if mine:
            ax.hist(mine, bins=bins, alpha=0.6, color=_ROTOR_COLOURS[rotor - 1],
                    label=f"rotor {rotor} ({len(mine)})")  # fmt: skip
    ax.set_xlabel("detection delay after the onset [s]")
    ax.set_ylabel("flights")
    ax.set_title("Detection delay per faulty rotor")
    if delays:
        ax.legend()
    return _save(figure, path)


def plot_confusion(scores: list[FlightScore], path: Path) -> str:
    figure, ax = _figure(5.0, 4.4)
    matrix = confusion(scores)
    ax.imshow(matrix, cmap="Blues")
    for i in range(5):
        for j in range(5):
            ax.text(j, i, str(matrix[i, j]), ha="center", va="center",
                    color="white" if matrix[i, j] > matrix.max() / 2 else "black")  # fmt: skip
    ax.set_xticks(range(5), _LABELS)
    ax.set_yticks(range(5), _LABELS)
    ax.set_xlabel("detected rotor (first alarm)")
    ax.set_ylabel("true faulty rotor")
    ax.set_title("Isolation")
    return _save(figure, path)


def plot_w_error(scores: list[FlightScore], path: Path) -> str:
    figure, ax = _figure()
    for rotor in range(1, 5):
        mine = [s for s in scores if s.true_rotor == rotor and s.w_hat is not None]
        if mine:
            ax.scatter([s.w for s in mine], [s.w_hat - s.w for s in mine], s=14,
                       color=_ROTOR_COLOURS[rotor - 1], label=f"rotor {rotor}")  # fmt: skip
    ax.axhline(0.0, color="grey", linewidth=0.8)
    ax.set_xlabel("true loss w")
    ax.set_ylabel("identified w_hat - w")
    ax.set_title("Identification error")
    if any(s.w_hat is not None for s in scores):
        ax.legend()
    return _save(figure, path)


def plot_outcomes(scores: list[FlightScore], path: Path) -> str:
    figure, ax = _figure()
    kinds = sorted({s.outcome for s in scores})
    faulty = Counter(s.outcome for s in scores if s.positive)
    healthy = Counter(s.outcome for s in scores if not s.positive)
    x = np.arange(len(kinds))
    ax.bar(x - 0.2, [faulty[k] for k in kinds], 0.4, label="with a fault")
    ax.bar(x + 0.2, [healthy[k] for k in kinds], 0.4, label="without")
    ax.set_xticks(x, kinds)
    ax.set_ylabel("flights")
    ax.set_title("Mission outcomes")
    ax.legend()
    return _save(figure, path)


def plot_roc(curve: RocCurve, flown_s: float | None, path: Path) -> str:
    figure, (ax_roc, ax_rate) = _figure(11.0, 4.2, cols=2)
    ax_roc.plot(curve.false_alarm, curve.detection, marker=".", color="tab:blue")
    if flown_s is not None:
        k = int(np.argmin(np.abs(np.log(curve.thresholds_s / flown_s))))
        ax_roc.plot(curve.false_alarm[k], curve.detection[k], "o", color="tab:red",
                    label=f"flown threshold {flown_s:g} w s")  # fmt: skip
        ax_roc.legend(loc="lower right")
    ax_roc.set_xlim(-0.02, 1.02)
    ax_roc.set_ylim(-0.02, 1.02)
    ax_roc.set_xlabel("share of flights with a false alarm")
    ax_roc.set_ylabel(f"share of the {curve.positives} faults detected")
    ax_roc.set_title("ROC over the monitor's threshold")
    ax_rate.semilogx(curve.thresholds_s, curve.false_alarms_per_hour, color="tab:red")
    ax_rate.set_xlabel("CUSUM threshold [w s]")
    ax_rate.set_ylabel("false alarms per flight hour", color="tab:red")
    twin = ax_rate.twinx()
    twin.semilogx(curve.thresholds_s, curve.detection, color="tab:blue")
    twin.set_ylabel("detected", color="tab:blue")
    twin.set_ylim(-0.02, 1.02)
    if flown_s is not None:
        ax_rate.axvline(flown_s, color="grey", linestyle="--", linewidth=0.8)
    return _save(figure, path)


def write_report(out_dir: Path, name: str, summary: dict, scores: list[FlightScore],
                 curve: RocCurve, flown_s: float | None, failures: list[dict]) -> Path:  # fmt: skip
    """report.md and its PNGs in out_dir; the path of report.md."""
    images = {
        "Detection delay": plot_delays(scores, out_dir / "delay_per_rotor.png"),
        "Isolation": plot_confusion(scores, out_dir / "confusion.png"),
        "Identification": plot_w_error(scores, out_dir / "w_error.png"),
        "Outcomes": plot_outcomes(scores, out_dir / "outcomes.png"),
        "ROC": plot_roc(curve, flown_s, out_dir / "roc.png"),
    }
    lines = [f"# Campaign `{name}`", "", "| figure | value | key in `--json` |",
             "| --- | --- | --- |"]  # fmt: skip
    lines += [f"| {_FIGURES.get(key, key)} | {_cell(value)} | `{key}` |"
              for key, value in summary.items()]  # fmt: skip
    for title, image in images.items():
        lines += ["", f"## {title}", "", f"![{title}]({image})"]
    lines += ["", _ROC_TEXT]
    if failures:
        lines += ["", f"## Failed flights ({len(failures)})", "", "| seed | error |",
                  "| --- | --- |"]  # fmt: skip
        lines += [f"| {f['seed']} | {str(f.get('error', '')).replace('|', '/')[:200]} |"
                  for f in failures[:50]]  # fmt: skip
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _cell(value) -> str:
    if isinstance(value, dict):
        return ", ".join(f"{k} {v}" for k, v in value.items()) or "-"
    return "-" if value is None else str(value)
