"""Kinematics core speed on the paper mission, beside its baselines in the same run.

The core is the compiled mission loop (services.native, native/mission_loop.cpp); beside it
the same loop in Python (Simulation's oracle, `core="python"`). Baselines: the reference
evaluation (Pinocchio computeCentroidalMap + getFrameJacobian + one LAPACK solve, the arrays
kept: the least one free-floating evaluation costs from Python; a control step needs two, so
1 / (2 × its time) bounds what a loop in Python could reach), and the Python loop on the
plain-numpy SpaceDyn. The machine is shared and noisy: the ratios hold, the absolute figures
drift. CPU time of this thread (time.thread_time) is used, the least of a few repeats, so that
other processes on the 2 cores count less.

Prints a table and writes bench/results/kinematics.json. Figures only: nothing here passes or
fails on time.

    python bench/kinematics.py [--seconds-numpy 3]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
import timeit
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dgesv

from services.floating import FreeFloating
from services.floating.spacedyn import SpaceDyn
from services.kinematics import Simulation
from services.messages import MissionSpec, load_mission
from services.planner import build_plan
from services.robot import load_robot

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "models" / "missions" / "paper-circle.yaml"


def run(spec: MissionSpec, state_rate: float, backend: str, seconds: float | None,
        repeat: int = 1) -> dict:
    robot = load_robot(spec.robot, spec.ee_frame)
    plan = build_plan(spec, robot)
    if seconds is not None:
        plan = plan.model_copy(update={"duration": seconds})
    best = float("inf")
    for _ in range(repeat):
        kin = SpaceDyn(robot) if backend == "numpy" else None
        sim = Simulation(plan.model_copy(update={"state_rate_hz": state_rate}), robot,
                         kinematics=kin, core="native" if backend == "native" else "python")
        started = time.thread_time()
        states = sum(1 for _ in sim.states())
        best = min(best, time.thread_time() - started)
    return {"backend": backend, "state_rate_hz": state_rate, "steps": sim.steps,
            "states": states, "cpu_s": best, "steps_per_s": sim.steps / best,
            "us_per_step": best / sim.steps * 1e6}


def reference_evaluation(spec: MissionSpec) -> float:
    """Seconds for the reference evaluation (computeCentroidalMap + getFrameJacobian + one
    dgesv, model, data and q kept), the least of several repeats."""
    robot = load_robot(spec.robot, spec.ee_frame)
    m, fid = robot.model, robot.ee_frame_id
    d, q = m.createData(), pin.neutral(m)
    q[7:] = np.radians(spec.initial.joints_deg or [])
    ccm, gfj, lwa = pin.computeCentroidalMap, pin.getFrameJacobian, pin.LOCAL_WORLD_ALIGNED

    def once() -> None:
        a = ccm(m, d, q)
        gfj(m, d, fid, lwa)
        dgesv(a[:, :6], a[:, 6:])

    n = 5000
    return min(timeit.repeat(once, number=n, repeat=9, timer=time.thread_time)) / n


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
    ap.add_argument("--repeat", type=int, default=2, help="runs of each, the fastest counts")
    args = ap.parse_args()
    spec = load_mission(PAPER)
    ref_before = reference_evaluation(spec)
    rows = [
        run(spec, spec.state_rate_hz, "native", None, args.repeat),
        run(spec, 1e-3, "native", None, args.repeat),
        run(spec, spec.state_rate_hz, "python", None, args.repeat),
        run(spec, 1e-3, "python", None, args.repeat),
        run(spec, spec.state_rate_hz, "numpy", args.seconds_numpy),
    ]
    ref = min(ref_before, reference_evaluation(spec))  # before and after: the quieter one
    bound = 1.0 / (2.0 * ref)
    evals = per_evaluation(spec)
    print(f"paper mission, control {spec.control.rate_hz:.0f} Hz, one core, "
          f"Python {platform.python_version()}")
    print(f"{'backend':<10} {'states':>10} {'steps':>8} {'cpu s':>8} {'steps/s':>10} {'us/step':>9}")
    for r in rows:
        label = f"{r['state_rate_hz']:g} Hz" if r["state_rate_hz"] >= 1 else "none"
        print(f"{r['backend']:<10} {label:>10} {r['steps']:>8} {r['cpu_s']:>8.2f} "
              f"{r['steps_per_s']:>10,.0f} {r['us_per_step']:>9.1f}")
    speedup = rows[2]["steps_per_s"] / rows[4]["steps_per_s"]
    print(f"Python loop on Pinocchio vs plain numpy (same loop, same equations): {speedup:.0f}x")
    compiled = {("states" if r["state_rate_hz"] >= 1 else "none"): r["steps_per_s"] /
                rows[i + 2]["steps_per_s"] for i, r in enumerate(rows[:2])}
    print(f"compiled loop vs the Python loop: {compiled['none']:.1f}x without output, "
          f"{compiled['states']:.1f}x with {spec.state_rate_hz:g} Hz states")
    fraction = {("states" if r["state_rate_hz"] >= 1 else "none"): r["steps_per_s"] / bound
                for r in rows[:2]}
    print(f"reference evaluation {ref * 1e6:.2f} us: two-evaluation bound {bound:,.0f} steps/s; "
          f"the core at {fraction['none']:.2f} of it without output, {fraction['states']:.2f} "
          f"with {spec.state_rate_hz:g} Hz states")
    # A sweep of the paper mission: each run is the core at the state rate (the collision
    # check and the recorder come on top), on one core, as many at once as there are cores.
    cores = os.cpu_count() or 1
    sweep = 1000 * rows[0]["steps"] / rows[0]["steps_per_s"] / cores
    print(f"projected 1000-run sweep of the paper mission (kinematics core, {cores} cores): "
          f"{sweep / 60:.1f} min")
    for name, e in evals.items():
        print(f"one evaluation ({name}): G, J*, probe pose {e['evaluate_us']:.1f} us; "
              f"G alone {e['base_map_us']:.1f} us")
    out = ROOT / "bench" / "results" / "kinematics.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"runs": rows, "evaluation": evals, "speedup": speedup,
                               "reference_evaluation_us": ref * 1e6, "bound_steps_per_s": bound,
                               "fraction_of_bound": fraction, "sweep_1000_s": sweep,
                               "compiled_vs_python": compiled,
                               "cores": cores,
                               "python": platform.python_version(),
                               "machine": platform.machine()}, indent=2))
    print(f"written to {out.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
