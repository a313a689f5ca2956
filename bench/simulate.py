"""`flyalong simulate` end to end on the paper mission (planning, kinematics, collision check,
MCAP recording and CSV text log, no plots), beside the kinematics core alone in the same run.

Prints a table and writes bench/results/simulate.json. Figures only: nothing passes or fails.
Times are CPU time of this thread, the least of `--repeat` runs (the machine is shared).

    python bench/simulate.py [--repeat 2]
"""

from __future__ import annotations

import argparse
import json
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=2, help="runs of each, the fastest counts")
    args = ap.parse_args()
    spec = load_mission(PAPER)
    robot = load_robot(spec.robot, spec.ee_frame)
    plan = build_plan(spec, robot)
    core = end = float("inf")
    steps = 0
    for _ in range(args.repeat):
        sim = Simulation(plan, robot)
        started = time.thread_time()
        for _state in sim.states():
            pass
        core = min(core, time.thread_time() - started)
        with tempfile.TemporaryDirectory() as tmp:
            started = time.thread_time()
            result = simulate_to(spec, Path(tmp), plots=False)
            end = min(end, time.thread_time() - started)
        steps = result.summary.steps
    out = {"mission": spec.id, "steps": steps, "status": result.summary.status,
           "verdict": result.summary.verdict, "simulate_cpu_s": end,
           "simulate_steps_per_s": steps / end, "core_cpu_s": core,
           "core_steps_per_s": sim.steps / core, "ratio": (steps / end) / (sim.steps / core),
           "python": platform.python_version(), "machine": platform.machine()}
    print(f"paper mission, {steps} control steps, {spec.state_rate_hz:g} Hz states, one core")
    print(f"  kinematics core alone           {out['core_steps_per_s']:>9,.0f} steps/s")
    print(f"  flyalong simulate (collision, MCAP, CSV) {out['simulate_steps_per_s']:>9,.0f} steps/s"
          f"  ({out['ratio']:.2f} of the core)  {out['status']}, {out['verdict']}")
    path = ROOT / "bench" / "results" / "simulate.json"
    path.write_text(json.dumps(out, indent=2))
    print(f"written to {path.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
