"""A sweep's report: pass rate, the spread of the base drift over the circle and of the
minimum clearance (histograms), the worst runs; as JSON and as one PNG."""

from __future__ import annotations

import json
import re
import textwrap
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from services.messages import Dispersion, Histogram, Spread, SweepReport, SweepRun, Threshold, WorstRun

WORST = 5
BINS = 10


def spread(values: list[float]) -> Spread:
    if not values:
        return Spread(n=0)
    a = np.asarray(values, dtype=float)
    counts, edges = np.histogram(a, bins=min(BINS, max(1, len(a))))
    return Spread(n=len(a), min=float(a.min()), max=float(a.max()), mean=float(a.mean()),
                  std=float(a.std()), histogram=Histogram(edges=edges.tolist(), counts=counts.tolist()))


def badness(run: SweepRun) -> tuple:
    """Sort key, worst first: not executed, failed, a collision, too close, not passed (not
    covered, where the sweep asks for it); then the smallest clearance, the least coverage, the
    largest drift."""
    rank = {"error": 0, "pending": 0, "running": 0, "failed": 1, "cancelled": 2}.get(run.status, 3)
    verdict = {"collision": 0, "clearance-violated": 1, "unchecked": 2}.get(run.verdict or "", 3)
    clearance = run.min_clearance if run.min_clearance is not None else float("inf")
    coverage = run.within_spec_percent if run.within_spec_percent is not None else float("inf")
    return (rank, verdict, run.passed is not False, clearance, coverage, -(run.drift_deg or 0.0),
            run.index)


COMPONENT = re.compile(r"^(.+)\[(\d+)\]$")


def vectors(dispersions: Sequence[Dispersion]) -> dict[str, list[str]]:
    """{field: its component paths}: the fields of which two or more components are dispersed,
    each with absolute values (an offset's size would be from the base, which runs do not
    keep)."""
    groups: dict[str, list[str]] = {}
    for d in dispersions:
        match = COMPONENT.match(d.path)
        if match is not None and not d.offset():
            groups.setdefault(match.group(1), []).append(d.path)
    return {field: paths for field, paths in groups.items() if len(paths) >= 2}


def thresholds(runs: list[SweepRun], dispersions: Sequence[Dispersion]) -> list[Threshold]:
    """For each vector dispersed absolutely (`vectors`): the size every run passed up to and the
    smallest that did not, over the runs that ended with an outcome."""
    out = []
    for field, paths in vectors(dispersions).items():
        sized = sorted((float(np.linalg.norm([r.values[p] for p in paths])), r) for r in runs
                       if r.status in ("completed", "failed") and all(p in r.values for p in paths))
        failing = [(size, r) for size, r in sized if not r.passed]
        if not failing:
            out.append(Threshold(field=field, components=paths, runs=len(sized),
                                 passed_up_to=sized[-1][0] if sized else None))
            continue
        size, first = failing[0]
        below = [s for s, r in sized if s < size]
        out.append(Threshold(
            field=field, components=paths, runs=len(sized),
            passed_up_to=below[-1] if below else None, first_failure=size,
            failure_index=first.index, failure_reason=first.reason or first.verdict,
            passed_above=sum(1 for s, r in sized if s > size and r.passed)))
    return out


def build(sweep_id: str, runs: list[SweepRun], dispersions: Sequence[Dispersion] = (),
          pass_requires: Sequence[str] = ("safe",), record: str = "failed") -> SweepReport:
    executed = [r for r in runs if r.status in ("completed", "failed", "cancelled")]
    passed = sum(1 for r in runs if r.passed)
    worst = sorted(runs, key=badness)[:WORST]
    return SweepReport(
        sweep_id=sweep_id, runs=len(runs), executed=len(executed), passed=passed,
        pass_rate=passed / len(runs) if runs else 0.0,
        statuses=dict(Counter(r.status for r in runs)),
        reasons=dict(Counter(r.reason for r in runs
                             if r.reason is not None and r.status != "completed")),
        verdicts=dict(Counter(r.verdict for r in runs if r.verdict is not None)),
        drift_deg=spread([r.drift_deg for r in runs if r.drift_deg is not None]),
        drift_mm=spread([r.drift_mm for r in runs if r.drift_mm is not None]),
        min_clearance=spread([r.min_clearance for r in runs if r.min_clearance is not None]),
        within_spec_percent=spread([r.within_spec_percent for r in runs
                                    if r.within_spec_percent is not None]),
        pass_requires=list(pass_requires), record=record,
        recorded=sum(1 for r in runs if r.recording is not None),
        worst=[WorstRun(index=r.index, mission_id=r.mission_id, status=r.status, reason=r.reason,
                        verdict=r.verdict, min_clearance=r.min_clearance, drift_deg=r.drift_deg,
                        within_spec_percent=r.within_spec_percent, values=r.values)
               for r in worst],
        thresholds=thresholds(runs, dispersions))


def describe_threshold(t: Threshold) -> str:
    """One line: from what size of the vector the runs stop passing."""
    up_to = "no run passed" if t.passed_up_to is None else \
        f"every run passed up to |{t.field}| = {t.passed_up_to:.4g}"
    if t.first_failure is None:
        return f"{up_to} ({t.runs} runs, none failed)"
    return (f"{up_to}; the first failure at {t.first_failure:.4g} (run #{t.failure_index}, "
            f"{t.failure_reason}); {t.passed_above} passed above it")


def describe_recordings(report: SweepReport) -> str:
    """One line: how many runs have a recording, and which the sweep asked for."""
    asked = {"all": "every run", "failed": "the runs that did not pass", "none": "none"}[report.record]
    return f"recordings: {report.recorded} of {report.runs} runs (record: {report.record}, {asked})"


def _threshold_axes(ax, t: Threshold, runs: list[SweepRun]) -> None:
    """Each run's size (the norm of t's components) by its outcome, the threshold marked."""
    for passed, y, colour, marker in ((True, 1, "tab:green", "o"), (False, 0, "tab:red", "x")):
        sizes = [float(np.linalg.norm([r.values[p] for p in t.components])) for r in runs
                 if r.status in ("completed", "failed") and bool(r.passed) == passed
                 and all(p in r.values for p in t.components)]
        ax.scatter(sizes, [y] * len(sizes), color=colour, marker=marker, alpha=0.7)
    if t.first_failure is not None:
        ax.axvline(t.first_failure, color="tab:red", linestyle="--",
                   label=f"first failure {t.first_failure:.3g}")
    if t.passed_up_to is not None:
        ax.axvline(t.passed_up_to, color="tab:green", linestyle=":",
                   label=f"all passed up to {t.passed_up_to:.3g}")
    ax.set(title=f"|{t.field}| by outcome", xlabel="size (norm of the components)",
           yticks=[0, 1], yticklabels=["failed", "passed"], ylim=(-0.5, 1.5))
    ax.legend(loc="center right", fontsize=8)


def write(report: SweepReport, runs: list[SweepRun], out_dir: Path) -> SweepReport:
    """report.json and report.png in `out_dir`; the report, with their names in `files`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    out_dir.mkdir(parents=True, exist_ok=True)
    report = report.model_copy(update={"files": ["report.json", "report.png"]})
    shown = report.thresholds[:1]  # a vector's size against the outcome, when there is one
    ratios = [1, 1, *([1] * len(shown)), 1.2]
    fig, axes = plt.subplots(1, len(ratios), figsize=(5 * len(ratios), 4.6),
                             gridspec_kw={"width_ratios": ratios})
    drift = [r.drift_deg for r in runs if r.drift_deg is not None]
    clearance = [r.min_clearance * 1e3 for r in runs if r.min_clearance is not None]
    ax = axes[0]
    if drift:
        ax.hist(drift, bins=min(BINS, len(drift)), color="tab:blue", edgecolor="white")
    ax.set(title="base drift over the closed circle", xlabel="base rotation (deg)", ylabel="runs")
    ax = axes[1]
    margins = {r.spec.safety_clearance * 1e3 for r in runs}
    if clearance:
        # Bins from the margin on: runs far above it show as a bar, not a hairline beside it.
        lo, hi = min([*clearance, *margins]), max(clearance)
        bins = np.linspace(lo, hi, BINS + 1) if hi > lo else min(BINS, len(clearance))
        ax.hist(clearance, bins=bins, color="tab:green", edgecolor="white")
    for m in margins:
        ax.axvline(m, color="tab:red", linestyle="--", label=f"margin {m:.0f} mm")
    ax.set(title="minimum clearance", xlabel="closest approach (mm)", ylabel="runs")
    ax.legend(loc="best", fontsize=8)
    for ax in axes[:2]:
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))  # counts of runs
    for ax, t in zip(axes[2:], shown, strict=False):
        _threshold_axes(ax, t, runs)
    ax = axes[-1]
    ax.axis("off")
    cov = report.within_spec_percent
    lines = [f"{report.sweep_id}", f"pass rate {report.pass_rate:.1%} ({report.passed}/{report.runs})"
             f": completed, {' and '.join(report.pass_requires)}",
             "statuses: " + ", ".join(f"{k} {v}" for k, v in sorted(report.statuses.items())),
             *(["reasons: " + ", ".join(f"{k} {v}" for k, v in sorted(report.reasons.items()))]
               if report.reasons else []),
             *[describe_threshold(t) for t in report.thresholds], describe_recordings(report),
             *([f"coverage within spec {cov.min:.1f}-{cov.max:.1f} % (mean {cov.mean:.1f}, "
                f"{cov.n} runs)"] if cov.n else []),
             "", "worst runs:"]
    for w in report.worst:
        c = f"{w.min_clearance * 1e3:.1f} mm" if w.min_clearance is not None else "-"
        d = f"{w.drift_deg:.3f} deg" if w.drift_deg is not None else "-"
        cv = f", covered {w.within_spec_percent:.1f} %" if w.within_spec_percent is not None else ""
        lines.append(f"  #{w.index} {w.status}{' (' + w.reason + ')' if w.reason else ''}, "
                     f"{w.verdict or '-'}, clearance {c}, drift {d}{cv}")
    wrapped = [part for line in lines for part in textwrap.wrap(line, 72, subsequent_indent="    ")
               or [""]]
    ax.text(0.0, 1.0, "\n".join(wrapped), va="top", ha="left", family="monospace", fontsize=8,
            transform=ax.transAxes)
    fig.tight_layout()
    fig.savefig(out_dir / "report.png", dpi=90)
    plt.close(fig)
    doc = json.loads(report.model_dump_json())
    doc["runs_detail"] = [{"index": r.index, "mission_id": r.mission_id, "seed": r.seed,
                           "values": r.values, "status": r.status, "reason": r.reason,
                           "verdict": r.verdict, "passed": r.passed, "drift_deg": r.drift_deg,
                           "drift_mm": r.drift_mm, "min_clearance": r.min_clearance,
                           "within_spec_percent": r.within_spec_percent,
                           "attempts": r.attempts, "recording": r.recording} for r in runs]
    (out_dir / "report.json").write_text(json.dumps(doc, indent=1))
    return report
