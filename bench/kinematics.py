"""Kinematics core speed on the paper mission, beside its baselines in the same run.

The core is the compiled mission loop (services.native, native/mission_loop.cpp); beside it
the same loop in Python (Simulation's oracle, `core="python"`). The bound is the reference
evaluation compiled (bench/reference/reference.cpp, built by this bench against the same pin
wheel with the core's flags): Pinocchio's computeCentroidalMap + getFrameJacobian + one 6×6 LU
solved for the arm's columns, every array kept. A control step needs two evaluations, so
1 / (2 × its time) is the two-evaluation bound, and the table gives the core's share of it.
Baselines kept beside it: the same reference evaluation from Python (one LAPACK dgesv: what a
loop in Python could reach at best), and the Python loop on the plain-numpy SpaceDyn. The
machine is shared and noisy: the ratios hold, the absolute figures drift. CPU time of this
thread (time.thread_time; the compiled reference its own thread's clock) is used, the least of
a few repeats, the references timed before and after the runs, so that other processes on the
2 cores count less.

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
from reference import load as load_reference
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


def start_q(spec: MissionSpec) -> tuple:
    """(robot, the configuration at the mission's start joints, base at the origin)."""
    robot = load_robot(spec.robot, spec.ee_frame)
    q = pin.neutral(robot.model)
    q[7:] = np.radians(spec.initial.joints_deg or [])
    return robot, q


def compiled_reference(spec: MissionSpec, eigen: bool = False) -> float:
    """Seconds for the reference evaluation in C++ (bench/reference), the least of several
    repeats of 20,000 in a row; its LU the core's (native/lu6.hpp), or with `eigen` Eigen's
    PartialPivLU (the same floats, its generic code)."""
    robot, q = start_q(spec)
    ref = load_reference().Reference(robot.model, robot.ee_frame_id, q)
    return ref.seconds(20000, 9, eigen)


def reference_evaluation(spec: MissionSpec) -> float:
    """Seconds for the reference evaluation from Python (computeCentroidalMap +
    getFrameJacobian + one dgesv, model, data and q kept), the least of several repeats."""
    robot, q = start_q(spec)
    m, fid = robot.model, robot.ee_frame_id
    d = m.createData()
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
    load_reference()  # built first (the first time a minute or two), not inside the timing
    ref_before, cref_before = reference_evaluation(spec), compiled_reference(spec)
    eref_before = compiled_reference(spec, eigen=True)
    rows = [
        run(spec, spec.state_rate_hz, "native", None, args.repeat),
        run(spec, 1e-3, "native", None, args.repeat),
        run(spec, spec.state_rate_hz, "python", None, args.repeat),
        run(spec, 1e-3, "python", None, args.repeat),
        run(spec, spec.state_rate_hz, "numpy", args.seconds_numpy),
    ]
    # Before and after the runs: the quieter one.
    ref = min(ref_before, reference_evaluation(spec))
    cref = min(cref_before, compiled_reference(spec))
    eref = min(eref_before, compiled_reference(spec, eigen=True))
    bound, python_bound = 1.0 / (2.0 * cref), 1.0 / (2.0 * ref)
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
    print(f"reference evaluation in C++ {cref * 1e6:.2f} us: two-evaluation bound {bound:,.0f} "
          f"steps/s; the core at {fraction['none']:.0%} of it without output, "
          f"{fraction['states']:.0%} with {spec.state_rate_hz:g} Hz states")
    print(f"  (with Eigen's PartialPivLU instead of the core's LU: {eref * 1e6:.2f} us, bound "
          f"{1 / (2 * eref):,.0f} steps/s, the core at {rows[1]['steps_per_s'] * 2 * eref:.0%})")
    print(f"reference evaluation from Python {ref * 1e6:.2f} us: bound {python_bound:,.0f} steps/s "
          f"(the Python loop at {rows[3]['steps_per_s'] / python_bound:.0%} of it without output)")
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
                               "reference_evaluation_us": cref * 1e6, "bound_steps_per_s": bound,
                               "eigen_lu_reference_evaluation_us": eref * 1e6,
                               "python_reference_evaluation_us": ref * 1e6,
                               "python_bound_steps_per_s": python_bound,
                               "fraction_of_bound": fraction, "sweep_1000_s": sweep,
                               "compiled_vs_python": compiled,
                               "cores": cores,
                               "python": platform.python_version(),
                               "machine": platform.machine()}, indent=2))
    print(f"written to {out.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
