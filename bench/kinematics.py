"""Kinematics core speed on the paper mission, beside a plain-numpy baseline, in one run.

Prints a table and writes bench/results/kinematics.json. Figures only: nothing here passes or
fails on time.

    python bench/kinematics.py [--seconds-numpy 3]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
import timeit
from pathlib import Path

import numpy as np

from services.floating import FreeFloating
from services.floating.spacedyn import SpaceDyn
from services.kinematics import Simulation
from services.messages import MissionSpec, load_mission
from services.planner import build_plan
from services.robot import load_robot

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "models" / "missions" / "paper-circle.yaml"


def run(spec: MissionSpec, state_rate: float, backend: str, seconds: float | None) -> dict:
    robot = load_robot(spec.robot, spec.ee_frame)
    plan = build_plan(spec, robot)
    if seconds is not None:
        plan = plan.model_copy(update={"duration": seconds})
    kin = SpaceDyn(robot) if backend == "numpy" else FreeFloating(robot)
    sim = Simulation(plan.model_copy(update={"state_rate_hz": state_rate}), robot, kinematics=kin)
    started = time.perf_counter()
    states = sum(1 for _ in sim.states())
    wall = time.perf_counter() - started
    return {"backend": backend, "state_rate_hz": state_rate, "steps": sim.steps,
            "states": states, "wall_s": wall, "steps_per_s": sim.steps / wall,
            "us_per_step": wall / sim.steps * 1e6}


def per_evaluation(spec: MissionSpec) -> dict:
    robot = load_robot(spec.robot, spec.ee_frame)
    theta = np.radians(spec.initial.joints_deg or [])
    out = {}
    for name, kin in (("pinocchio", FreeFloating(robot)), ("numpy", SpaceDyn(robot))):
        n = 20000 if name == "pinocchio" else 300
        out[name] = {
            "evaluate_us": timeit.timeit(lambda k=kin: k.evaluate(theta), number=n) / n * 1e6,
            "base_map_us": timeit.timeit(lambda k=kin: k.base_map(theta), number=n) / n * 1e6,
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds-numpy", type=float, default=3.0,
                    help="simulated seconds for the (slow) numpy baseline")
    args = ap.parse_args()
    spec = load_mission(PAPER)
    rows = [
        run(spec, spec.state_rate_hz, "pinocchio", None),
        run(spec, 1e-3, "pinocchio", None),
        run(spec, spec.state_rate_hz, "numpy", args.seconds_numpy),
    ]
    evals = per_evaluation(spec)
    print(f"paper mission, control {spec.control.rate_hz:.0f} Hz, one core, "
          f"Python {platform.python_version()}")
    print(f"{'backend':<10} {'states':>10} {'steps':>8} {'wall s':>8} {'steps/s':>10} {'us/step':>9}")
    for r in rows:
        label = f"{r['state_rate_hz']:g} Hz" if r["state_rate_hz"] >= 1 else "none"
        print(f"{r['backend']:<10} {label:>10} {r['steps']:>8} {r['wall_s']:>8.2f} "
              f"{r['steps_per_s']:>10,.0f} {r['us_per_step']:>9.1f}")
    speedup = rows[0]["steps_per_s"] / rows[2]["steps_per_s"]
    print(f"pinocchio core vs plain numpy (same loop, same equations): {speedup:.0f}x")
    for name, e in evals.items():
        print(f"one evaluation ({name}): G, J*, probe pose {e['evaluate_us']:.1f} us; "
              f"G alone {e['base_map_us']:.1f} us")
    out = ROOT / "bench" / "results" / "kinematics.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"runs": rows, "evaluation": evals, "speedup": speedup,
                               "python": platform.python_version(),
                               "machine": platform.machine()}, indent=2))
    print(f"written to {out.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
