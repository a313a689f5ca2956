"""`flyalong sweep`: plan, store, run on Ray, report (docs/sweeps.md)."""

from __future__ import annotations

import argparse
import sys

from pydantic import ValidationError

from services.messages import MissionFileError, SweepReport, SweepRun, SweepSpec, format_validation_error
from services.sweep import SweepError
from services.sweep.report import describe_recordings, describe_threshold

DONE = ("completed", "failed", "cancelled", "error")


def _fmt(x: float | None, scale: float = 1.0, unit: str = "") -> str:
    return "-" if x is None else f"{x * scale:.4g}{unit}"


def describe_runs(runs: list[SweepRun]) -> list[str]:
    lines = []
    for r in runs:
        shown = ", ".join(f"{p} = {v:.6g}" for p, v in r.values.items())
        lines.append(f"{r.mission_id}  seed {r.seed}  {shown}")
    return lines


def describe_report(report: SweepReport) -> list[str]:
    lines = ["runs: " + ", ".join(f"{n} {s}" for s, n in sorted(report.statuses.items()))
             + (" (verdicts: " + ", ".join(f"{n} {v}" for v, n in sorted(report.verdicts.items())) + ")"
                if report.verdicts else "")]
    if report.reasons:
        lines.append("failures: " + ", ".join(f"{n} {r}" for r, n in sorted(report.reasons.items())))
    d, c = report.drift_deg, report.min_clearance
    if d.n:
        lines.append(f"base drift over the circle: {d.min:.4f} .. {d.max:.4f} deg "
                     f"(mean {d.mean:.4f}, std {d.std:.4f}, {d.n} runs)")
    if c.n:
        lines.append(f"min clearance: {_fmt(c.min, 1e3)} .. {_fmt(c.max, 1e3)} mm "
                     f"(mean {_fmt(c.mean, 1e3)}, std {_fmt(c.std, 1e3)})")
    v = report.within_spec_percent
    if v.n:
        lines.append(f"coverage within spec: {v.min:.1f} .. {v.max:.1f} % (mean {v.mean:.1f}, "
                     f"{v.n} runs)")
    lines += [describe_threshold(t) for t in report.thresholds]
    lines.append(describe_recordings(report))
    for w in report.worst[:3]:
        lines.append(f"  worst: {w.mission_id} {w.status}{' (' + w.reason + ')' if w.reason else ''}"
                     f" {w.verdict or ''}, clearance {_fmt(w.min_clearance, 1e3, ' mm')}, "
                     f"drift {_fmt(w.drift_deg, 1.0, ' deg')}")
    return lines


def run_sweep_command(args: argparse.Namespace) -> int:
    from services.api.config import load_api_config
    from services.api.store import Store
    from services.api.sweeps import RERUN, SweepBook, SweepConflict, plan_sweep, sweep_dir
    from services.sweep.loading import load_sweep

    if (args.sweep is None) == (args.rerun_failed is None):
        print("flyalong: error: sweep: give a sweep file, or --rerun-failed SWEEP_ID", file=sys.stderr)
        return 2
    config = load_api_config()
    only: list[int] | None = None
    if args.sweep is not None:
        spec, base = load_sweep(args.sweep)
        spec = _with_options(spec, args)
        try:
            sweep_id, runs = plan_sweep(spec, base, args.id)
        except SweepError as err:
            raise MissionFileError(f"{args.sweep}: {err}") from None
        if args.dry_run:
            for line in describe_runs(runs):
                print(line)
            print(f"{len(runs)} runs (dry run: nothing stored, nothing run)")
            return 0
    store = Store(config.database_url)
    book = SweepBook(store)
    try:
        if args.sweep is not None:
            out_dir = sweep_dir(config.recordings, sweep_id).resolve()
            try:
                book.create(sweep_id, spec, _base_spec(spec, base), runs, out_dir)
            except SweepConflict:
                print(f"flyalong: error: --id: sweep {sweep_id!r} exists already", file=sys.stderr)
                return 2
        else:
            sweep_id = args.rerun_failed
            row = book.get(sweep_id)
            if row is None:
                print(f"flyalong: error: --rerun-failed: no sweep {sweep_id!r} in {config.database_url}",
                      file=sys.stderr)
                return 2
            out_dir = row.out_dir
            runs = [r for r in book.runs(sweep_id) if r.status in RERUN]
            only = [r.index for r in runs]
            if args.dry_run:
                for line in describe_runs(runs):
                    print(line)
                print(f"{len(runs)} runs of {sweep_id} to run again (dry run: nothing run)")
                return 0
        return _carry_out(args, book, sweep_id, runs, only, out_dir)
    finally:
        store.close()


def _with_options(spec: SweepSpec, args: argparse.Namespace) -> SweepSpec:
    """The sweep file's spec with --seed, --runs and --record in place of its own, validated
    as the file's fields are (an error names the option)."""
    given = {name: getattr(args, name, None) for name in ("seed", "runs", "record")}
    given = {name: v for name, v in given.items() if v is not None}
    if not given:
        return spec
    try:
        return SweepSpec.model_validate({**spec.model_dump(), **given})
    except ValidationError as err:
        raise MissionFileError("; ".join("--" + e for e in format_validation_error(err))) from None


def _base_spec(spec, base: dict):
    from services.sweep import apply_overrides

    return apply_overrides(spec, base)


def _carry_out(args, book, sweep_id: str, runs: list[SweepRun], only, out_dir) -> int:
    from tqdm import tqdm

    from services.api.sweeps import conduct
    from services.sweep.executor import ensure_ray

    where = ensure_ray(args.workers)
    print(f"sweep {sweep_id}: {len(runs)} runs on Ray ({where}); recordings and report in {out_dir}",
          flush=True)
    bar = None if args.quiet else tqdm(total=len(runs), unit="run", desc=sweep_id, dynamic_ncols=True,
                                       disable=None)  # none where stderr is no terminal
    passed = 0

    def on_change(run: SweepRun) -> None:
        nonlocal passed
        if bar is None or run.status not in DONE:
            return
        passed += bool(run.passed)
        bar.set_postfix(passed=passed, refresh=False)
        bar.update(1)

    try:
        report = conduct(book, sweep_id, only, publish=not args.no_bus, workers=args.workers,
                         on_change=on_change, timeout=args.timeout)
    except KeyboardInterrupt:
        if bar is not None:
            bar.close()
        print(f"interrupted: `flyalong sweep --rerun-failed {sweep_id}` runs the rest", file=sys.stderr)
        return 130
    finally:
        if bar is not None:
            bar.close()
    for line in describe_report(report):
        print(line)
    print(f"report: {', '.join(str(out_dir) + '/' + f for f in report.files)}")
    errors = report.statuses.get("error", 0)
    if errors:
        print(f"{errors} runs could not be executed: `flyalong sweep --rerun-failed {sweep_id}`",
              file=sys.stderr)
    print(f"pass rate {report.pass_rate:.1%} ({report.passed}/{report.runs} runs completed and "
          f"{' and '.join(report.pass_requires)})")
    if errors:
        return 1
    if args.require_pass and report.passed < report.runs:
        return 4
    return 0
