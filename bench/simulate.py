"""`flyalong simulate` end to end on the paper mission (planning, kinematics, collision check,
MCAP recording with its Foxglove channels and CSV text log, no plots), beside the kinematics
core alone with its 100 Hz states (RobotStates built), in the same run.

The pipeline twice: as `flyalong simulate` flies it (the states and Clearances as lines,
services.simulate.pipeline.fly_lines), and on the message objects' path (a state sink asks for
the RobotStates: what every mission flew before, the same files); each with the mission's
coverage (as the paper mission asks for it) and without (its coverage taken out: what the
check, the recording and the text log cost alone).

Prints a table and writes bench/results/simulate.json. Figures only: nothing passes or fails.
Times are CPU time of this thread (nothing here runs on another), the least of `--repeat`
runs (the machine is shared).

    python bench/simulate.py [--repeat 2]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

from services.kinematics import Simulation
from services.messages import load_mission
from services.planner import build_plan
from services.robot import load_robot
from services.simulate.pipeline import simulate_to

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "models" / "missions" / "paper-circle.yaml"


def pipeline_s(spec, objects: bool) -> tuple[float, object]:
    """(CPU seconds, result) of one simulate_to, on the lines' path or the objects'."""
    with tempfile.TemporaryDirectory() as tmp:
        started = time.thread_time()
        result = simulate_to(spec, Path(tmp), plots=False,
                             sinks=[lambda _s: None] if objects else ())
        return time.thread_time() - started, result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=2, help="runs of each, the fastest counts")
    args = ap.parse_args()
    spec = load_mission(PAPER)
    bare = spec.model_copy(update={"coverage": None})
    robot = load_robot(spec.robot, spec.ee_frame)
    plan = build_plan(spec, robot)
    cases = {"lines": (spec, False), "objects": (spec, True),
             "lines_no_coverage": (bare, False), "objects_no_coverage": (bare, True)}
    core = float("inf")
    best = dict.fromkeys(cases, float("inf"))
    results = {}
    for _ in range(args.repeat):  # in turns, so that a load spike spreads over all of them
        sim = Simulation(plan, robot)
        started = time.thread_time()
        for _state in sim.states():
            pass
        core = min(core, time.thread_time() - started)
        for name, (s, objects) in cases.items():
            cpu, results[name] = pipeline_s(s, objects)
            best[name] = min(best[name], cpu)
    steps = results["lines"].summary.steps
    core_rate = sim.steps / core
    out = {"mission": spec.id, "steps": steps, "status": results["lines"].summary.status,
           "verdict": results["lines"].summary.verdict, "core_cpu_s": core,
           "core_steps_per_s": core_rate,
           "cases": {name: {"cpu_s": cpu, "steps_per_s": steps / cpu,
                            "ratio": steps / cpu / core_rate} for name, cpu in best.items()},
           "load": os.getloadavg()[0], "python": platform.python_version(),
           "machine": platform.machine()}
    # What bench/run's table reads: flyalong simulate as it runs.
    out.update(simulate_cpu_s=best["lines"], simulate_steps_per_s=steps / best["lines"],
               ratio=steps / best["lines"] / core_rate)
    print(f"paper mission, {steps} control steps, {spec.state_rate_hz:g} Hz states, one core, "
          f"load average {out['load']:.1f}")
    print(f"  kinematics core alone (RobotStates at {spec.state_rate_hz:g} Hz)   "
          f"{core_rate:>9,.0f} steps/s")
    labels = {"lines": "flyalong simulate (collision, MCAP, CSV, coverage)",
              "objects": "  the same on the objects' path",
              "lines_no_coverage": "flyalong simulate, coverage taken out",
              "objects_no_coverage": "  the same on the objects' path"}
    for name, c in out["cases"].items():
        print(f"  {labels[name]:<52} {c['steps_per_s']:>9,.0f} steps/s  "
              f"({c['ratio']:.2f} of the core)")
    print(f"  {results['lines'].summary.status}, {results['lines'].summary.verdict}")
    path = ROOT / "bench" / "results" / "simulate.json"
    path.write_text(json.dumps(out, indent=2))
    print(f"written to {path.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
