"""Sweep figures, in one run: runs per minute of the same sweep (the first runs of
models/sweeps/paper-dispersions.yaml) done four ways, against the first as the baseline:

  in process    one after another in this process (the work of one Ray task each: fly, write
                the recording and the text log), no Ray
  ray 1 worker  a local Ray instance with 1 CPU
  ray 2 workers a local Ray instance with 2 CPUs: scaling efficiency = rate(2) / (2 rate(1))
  live services the same missions submitted at once to `flyalong up` (planner, kinematics,
                monitor, collision, recorder; one instance each), flown flat out

Each way runs `--rounds` times, in turns, and the best round counts (the machine is shared
and its load swings). Ray's start (seconds) is reported apart; the sweep's wall time includes
each worker's first imports, as a real sweep's does. Figures only, never pass/fail. Writes
bench/results/sweep.json.

    python bench/sweep.py [--runs 4] [--rounds 2] [--short]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from services.messages import MissionSpec, SweepRun  # noqa: E402
from services.sweep import expand  # noqa: E402
from services.sweep.loading import load_sweep  # noqa: E402
from tests.support.system import System  # noqa: E402

PRESET = ROOT / "models" / "sweeps" / "paper-dispersions.yaml"


def planned(runs: int, short: bool) -> list[SweepRun]:
    spec, base = load_sweep(PRESET)
    if short:
        from tests.support.missions import short_paper

        base = short_paper(MissionSpec.model_validate(base)).model_dump(mode="json", exclude_none=True)
    return expand(spec.model_copy(update={"runs": runs}), base, f"bench-{int(time.time())}")


def rate(n: int, wall: float) -> float:
    return 60.0 * n / wall


def in_process(runs: list[SweepRun], out: Path) -> dict:
    from services.sweep.task import execute

    started = time.perf_counter()
    results = [execute(r.spec.model_dump_json(), str(out), publish=False) for r in runs]
    wall = time.perf_counter() - started
    ok = sum(1 for x in results if '"status":"completed"' in x["summary"])
    return {"wall_s": wall, "runs_per_min": rate(len(runs), wall), "completed": ok}


def on_ray(runs: list[SweepRun], out: Path, workers: int) -> dict:
    import ray

    from services.sweep.executor import Options, ensure_ray, execute_runs

    started = time.perf_counter()
    ensure_ray(workers)
    ray_start = time.perf_counter() - started
    try:
        started = time.perf_counter()
        done = execute_runs(runs, Options(out_dir=out, retries=0, timeout=900, publish=False),
                            lambda _run, _events: None)
        wall = time.perf_counter() - started
    finally:
        ray.shutdown()
    return {"workers": workers, "ray_start_s": ray_start, "wall_s": wall,
            "runs_per_min": rate(len(runs), wall),
            "completed": sum(1 for r in done if r.status == "completed"),
            "run_wall_s_mean": sum(r.wall_time or 0 for r in done) / max(1, len(done))}


def live(runs: list[SweepRun]) -> dict:
    from services.client import submit

    system = System(only=("planner", "kinematics", "monitor", "collision", "recorder"))
    system.start()
    try:
        with system.bus() as bus:
            outcomes: list[str] = []
            lock = threading.Lock()

            def one(r: SweepRun) -> None:
                spec = MissionSpec.model_validate({**r.spec.model_dump(exclude_none=True),
                                                   "realtime_factor": float("inf")})
                out = submit(bus, spec, on_state=lambda _s: None, timeout=900)
                with lock:
                    outcomes.append(out.event.kind)

            started = time.perf_counter()
            threads = [threading.Thread(target=one, args=(r,)) for r in runs]
            for t in threads:
                t.start()
            for t in threads:
                t.join()
            wall = time.perf_counter() - started
    finally:
        system.stop()
    return {"wall_s": wall, "runs_per_min": rate(len(runs), wall),
            "completed": outcomes.count("completed")}


CONFIGS = ("in_process", "ray_1", "ray_2", "live_services")


def measure(config: str, runs: list[SweepRun], tmp: Path) -> dict:
    out = tmp / f"{config}-{time.monotonic_ns()}"
    if config == "in_process":
        return in_process(runs, out)
    if config == "ray_1":
        return on_ray(runs, out, 1)
    if config == "ray_2":
        return on_ray(runs, out, 2)
    return live(runs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=4)
    ap.add_argument("--rounds", type=int, default=2,
                    help="each way this many times, in turns (the machine is shared: the best counts)")
    ap.add_argument("--short", action="store_true",
                    help="the short paper mission (tests' short_paper: 24.5 s at 500 Hz)")
    args = ap.parse_args()
    runs = planned(args.runs, args.short)
    mission = "short paper (24.5 s at 500 Hz)" if args.short else "paper (85 s at 1 kHz)"
    print(f"{len(runs)} runs of the {mission} mission, paper-dispersions values; "
          f"{args.rounds} rounds, each way in turn", flush=True)
    rounds: dict[str, list[dict]] = {c: [] for c in CONFIGS}
    with tempfile.TemporaryDirectory(prefix="flyalong-bench-sweep-") as tmp:
        for k in range(args.rounds):
            order = CONFIGS[k % len(CONFIGS):] + CONFIGS[:k % len(CONFIGS)]
            for config in order:
                r = measure(config, runs, Path(tmp))
                rounds[config].append(r)
                extra = f"; Ray started in {r['ray_start_s']:.1f} s" if "ray_start_s" in r else ""
                print(f"  round {k + 1}  {config:14s} {r['runs_per_min']:6.2f} runs/min  "
                      f"({r['wall_s']:.1f} s, {r['completed']}/{len(runs)} completed{extra})", flush=True)
    best = {c: max(rs, key=lambda r: r["runs_per_min"]) for c, rs in rounds.items()}
    rate_of = {c: b["runs_per_min"] for c, b in best.items()}
    efficiency = rate_of["ray_2"] / (2 * rate_of["ray_1"])
    print("best of the rounds:")
    for c in CONFIGS:
        print(f"  {c:14s} {rate_of[c]:6.2f} runs/min  = {rate_of[c] / rate_of['in_process']:.2f}x in process")
    print(f"  scaling efficiency, 2 Ray workers against 1: {efficiency:.0%}")
    result = {"runs": len(runs), "mission": mission, "rounds": rounds, "best_runs_per_min": rate_of,
              "scaling_efficiency_2_workers": efficiency,
              "ratio_to_in_process": {c: rate_of[c] / rate_of["in_process"] for c in CONFIGS}}
    out = ROOT / "bench" / "results" / "sweep.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    print(f"written to {out.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
