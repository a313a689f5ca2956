"""Sweep figures, in one run: runs per minute of models/sweeps/paper-dispersions.yaml (the paper
mission, 85 s at 1 kHz, its initial joints and target dispersed), against the old path as the
baseline:

  old path      in process, one after another, each run as a sweep flew it before `record`:
                its recording and text log written, its coverage computed (`record: all`,
                `pass_requires: [safe, covered]`); the first --old-runs runs
  in process    in process, one after another, the sweep's default (`record: failed`, the
                coverage not asked for: docs/decisions/0047), no Ray
  ray 1 worker  the same on a local Ray instance with 1 CPU (executor.execute_runs)
  ray 2 workers the same with 2 CPUs: scaling = rate(2) / rate(1)
  full sweep    `flyalong sweep models/sweeps/paper-dispersions.yaml --runs N --workers 2
                --no-bus` as a user runs it (its own process: Ray's start, the database, the
                report), N = --full-runs (default 1000), timed from its start to its exit;
                the runs that ended over that time (--full-minutes M stops it after M minutes,
                as a Ctrl-C: the figure is then partial, and says so)

The small ways run `--rounds` times in turns and the best round counts (the machine is shared
and its load swings); the full sweep runs once. Each way's wall time includes its workers'
first imports, as a real sweep's does; Ray's start is reported apart. The load average before
and after each way is written with it. Figures only, never pass/fail. Writes
bench/results/sweep.json.

    python bench/sweep.py [--runs 100] [--rounds 2] [--old-runs 4] [--full-runs 1000]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sqlite3
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from services.messages import SweepRun  # noqa: E402
from services.sweep import expand  # noqa: E402
from services.sweep.loading import load_sweep  # noqa: E402

PRESET = ROOT / "models" / "sweeps" / "paper-dispersions.yaml"
MISSION = "paper (85 s at 1 kHz)"


def planned(runs: int) -> tuple[list[SweepRun], tuple[str, ...], str]:
    spec, base = load_sweep(PRESET)
    spec = spec.model_copy(update={"runs": runs})
    return expand(spec, base, f"bench-{int(time.time())}"), tuple(spec.pass_requires), spec.record


def rate(n: int, wall: float) -> float:
    return 60.0 * n / wall


def load() -> float:
    return os.getloadavg()[0]


def in_process(runs: list[SweepRun], out: Path, record: str, requires: tuple[str, ...]) -> dict:
    from services.sweep.task import execute

    started = time.perf_counter()
    results = [execute(r.spec.model_dump_json(), str(out), False, record, requires) for r in runs]
    wall = time.perf_counter() - started
    return {"wall_s": wall, "runs_per_min": rate(len(runs), wall),
            "completed": sum(1 for x in results if '"status":"completed"' in x["summary"]),
            "recorded": sum(1 for x in results if x["recording"] is not None)}


def on_ray(runs: list[SweepRun], out: Path, workers: int, record: str,
           requires: tuple[str, ...]) -> dict:
    import ray

    from services.sweep.executor import Options, ensure_ray, execute_runs

    started = time.perf_counter()
    ensure_ray(workers)
    ray_start = time.perf_counter() - started
    try:
        started = time.perf_counter()
        done = execute_runs(runs, Options(out_dir=out, retries=0, timeout=900, publish=False,
                                          pass_requires=requires, record=record),
                            lambda _run, _events: None)
        wall = time.perf_counter() - started
    finally:
        ray.shutdown()
    return {"workers": workers, "ray_start_s": ray_start, "wall_s": wall,
            "runs_per_min": rate(len(runs), wall),
            "completed": sum(1 for r in done if r.status == "completed"),
            "recorded": sum(1 for r in done if r.recording is not None),
            "run_wall_s_mean": sum(r.wall_time or 0 for r in done) / max(1, len(done))}


def full_sweep(n: int, workers: int, tmp: Path, limit_s: float = 0.0) -> dict:
    """`flyalong sweep` as a user runs it, in its own process, its database and recordings in
    `tmp`; `started_s`: when it printed that its runs go to Ray (planned, stored, Ray up). The
    runs that ended are counted in its database, so that a sweep stopped after `limit_s` (a
    Ctrl-C, as a user would: a shared machine too loaded to wait for) still gives the rate it
    ran at, said to be partial."""
    # Its own local Ray and its own SQLite in `tmp`, whatever this shell points at.
    inherited = {k: v for k, v in os.environ.items() if k not in ("RAY_ADDRESS", "FLYALONG_DATABASE_URL")}
    env = {**inherited, "FLYALONG_DATA": str(tmp / "var"),
           "FLYALONG_RECORDINGS": str(tmp / "recordings"), "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "services.cli", "sweep", str(PRESET), "--runs", str(n),
           "--workers", str(workers), "--no-bus", "--quiet", "--id", f"bench-full-{os.getpid()}"]
    started = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, text=True)
    stop = threading.Timer(limit_s, proc.send_signal, [signal.SIGINT]) if limit_s > 0 else None
    if stop is not None:
        stop.start()
    assert proc.stdout is not None
    lines, dispatched = [], None
    for line in proc.stdout:
        if dispatched is None and " runs on Ray " in line:
            dispatched = time.perf_counter() - started
        lines.append(line.rstrip("\n"))
    code = proc.wait()
    wall = time.perf_counter() - started
    if stop is not None:
        stop.cancel()
    with sqlite3.connect(tmp / "var" / "flyalong.db") as db:
        statuses = dict(db.execute("SELECT status, count(*) FROM sweep_runs GROUP BY status"))
        recorded = db.execute("SELECT count(*) FROM sweep_runs WHERE recording IS NOT NULL").fetchone()[0]
    ended = sum(statuses.get(k, 0) for k in ("completed", "failed", "cancelled"))
    return {"runs": n, "workers": workers, "exit_code": code, "interrupted": code == 130,
            "ended": ended, "wall_s": wall, "runs_per_min": rate(ended, wall), "started_s": dispatched,
            "runs_per_min_after_start": rate(ended, wall - dispatched) if dispatched else None,
            "statuses": statuses, "recorded": recorded, "last_lines": lines[-4:]}


SMALL = ("old_in_process", "in_process", "ray_1", "ray_2")


def measure(way: str, runs: list[SweepRun], old_runs: int, tmp: Path, record: str,
            requires: tuple[str, ...]) -> dict:
    out = tmp / f"{way}-{time.monotonic_ns()}"
    before = load()
    if way == "old_in_process":
        r = in_process(runs[:old_runs], out, "all", (*requires, "covered"))
    elif way == "in_process":
        r = in_process(runs, out, record, requires)
    else:
        r = on_ray(runs, out, int(way[-1]), record, requires)
    return {**r, "load_before": before, "load_after": load()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=100, help="runs of the small ways (default 100)")
    ap.add_argument("--rounds", type=int, default=2,
                    help="each small way this many times, in turns (the machine is shared: the best counts)")
    ap.add_argument("--old-runs", type=int, default=4, help="runs of the old path (default 4: ~4 s each)")
    ap.add_argument("--full-runs", type=int, default=1000, help="runs of the full sweep (0: none)")
    ap.add_argument("--workers", type=int, default=2, help="Ray CPUs of the full sweep (default 2)")
    ap.add_argument("--full-minutes", type=float, default=0.0,
                    help="stop the full sweep after this long (Ctrl-C) and count the runs that ended "
                         "(default 0: to its end)")
    args = ap.parse_args()
    runs, requires, record = planned(args.runs)
    print(f"{len(runs)} runs of the {MISSION} mission, paper-dispersions values (record: {record}); "
          f"the old path on {args.old_runs}; {args.rounds} rounds, each way in turn; "
          f"load average {load():.1f}", flush=True)
    rounds: dict[str, list[dict]] = {w: [] for w in SMALL}
    with tempfile.TemporaryDirectory(prefix="flyalong-bench-sweep-") as tmp:
        for k in range(args.rounds):
            order = SMALL[k % len(SMALL):] + SMALL[:k % len(SMALL)]
            for way in order:
                r = measure(way, runs, args.old_runs, Path(tmp), record, requires)
                rounds[way].append(r)
                n = args.old_runs if way == "old_in_process" else len(runs)
                extra = f"; Ray started in {r['ray_start_s']:.1f} s" if "ray_start_s" in r else ""
                print(f"  round {k + 1}  {way:15s} {r['runs_per_min']:7.1f} runs/min  ({r['wall_s']:.1f} s, "
                      f"{r['completed']}/{n} completed, {r['recorded']} recorded{extra}; load "
                      f"{r['load_before']:.1f} -> {r['load_after']:.1f})", flush=True)
        full = None
        if args.full_runs > 0:
            before = load()
            print(f"  full sweep: {args.full_runs} runs, `flyalong sweep ... --workers {args.workers}` "
                  f"(load {before:.1f})", flush=True)
            full = {**full_sweep(args.full_runs, args.workers, Path(tmp), 60 * args.full_minutes),
                    "load_before": before, "load_after": load()}
            partial = f"INTERRUPTED after {full['ended']} runs, " if full["interrupted"] else ""
            print(f"  full sweep      {full['runs_per_min']:7.1f} runs/min  ({partial}"
                  f"{full['wall_s']:.1f} s = {full['wall_s'] / 60:.2f} min, exit {full['exit_code']}, "
                  f"{full['statuses']}, "
                  f"{full['recorded']} recorded; started in {full['started_s'] or 0:.1f} s; load "
                  f"{full['load_before']:.1f} -> {full['load_after']:.1f})", flush=True)
    best = {w: max(rs, key=lambda r: r["runs_per_min"]) for w, rs in rounds.items()}
    rate_of = {w: b["runs_per_min"] for w, b in best.items()}
    if full is not None:
        rate_of["full_sweep" if not full["interrupted"] else "full_sweep_partial"] = full["runs_per_min"]
    base = rate_of["old_in_process"]
    scaling = rate_of["ray_2"] / rate_of["ray_1"]
    print("best of the rounds (the full sweep: its one run):")
    print(f"  {'way':15s} {'runs/min':>9s}  vs old path")
    for w, v in rate_of.items():
        print(f"  {w:15s} {v:9.1f}  {v / base:6.1f}x")
    print(f"  Ray 2 workers against 1: {scaling:.2f}x")
    result = {"mission": MISSION, "runs": len(runs), "old_runs": args.old_runs, "record": record,
              "rounds": rounds, "full_sweep": full, "best_runs_per_min": rate_of,
              "ray_2_over_ray_1": scaling,
              "ratio_to_old_path": {w: v / base for w, v in rate_of.items()},
              "cores": os.cpu_count()}
    out = ROOT / "bench" / "results" / "sweep.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    print(f"written to {out.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
