"""Bus figures, in one run: state-message latency between two processes on loopback (median,
p99) and the paper mission's wall time distributed (flyalong up + submit; the faster of two
flights on one system) vs in process (the faster of two), with
the CPU seconds each process spent on it (where the distributed time goes: on 2 cores the
services' CPU together bounds the wall time from below).

Prints a table and writes bench/results/bus.json. Figures only, never pass/fail.

    python bench/bus.py [--messages 5000] [--rate 1000]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from services.bus import Bus, BusConfig  # noqa: E402
from services.client import submit  # noqa: E402
from services.messages import MissionSpec, RobotState, lines, load_mission  # noqa: E402
from services.simulate import run_mission  # noqa: E402
from tests.support.system import System, cpu_seconds, free_port  # noqa: E402

PAPER = ROOT / "models" / "missions" / "paper-circle.yaml"


def sample_states(n: int) -> list[bytes]:
    spec = load_mission(PAPER)
    states: list[RobotState] = []
    run_mission(spec, [states.append])
    payloads = [s.model_dump_json().encode() for s in states]
    return (payloads * (n // len(payloads) + 1))[:n]


def publisher(endpoint: str, n: int, rate: float) -> None:
    """Child process: publish n real RobotState payloads at `rate`, each with its send time
    (ns, CLOCK_REALTIME: the same clock in both processes) as the Zenoh attachment."""
    import zenoh

    payloads = sample_states(n)
    with Bus(BusConfig(connect=(endpoint,))) as bus:
        time.sleep(1.0)  # let the subscriber's interest arrive
        pub = bus.session.declare_publisher(bus.keys.mission("bench", "state"),
                                            congestion_control=zenoh.CongestionControl.BLOCK)
        start = time.perf_counter()
        for i, p in enumerate(payloads):
            delay = start + i / rate - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            pub.put(p, attachment=time.time_ns().to_bytes(8, "little"))
        time.sleep(0.5)
        pub.undeclare()


def latency(n: int, rate: float) -> dict:
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    lat: list[float] = []
    with Bus(BusConfig(connect=(endpoint,)).seed()) as bus:
        def on_sample(s) -> None:  # only arithmetic: nothing that could block the session
            lat.append((time.time_ns() - int.from_bytes(s.attachment.to_bytes(), "little")) / 1e6)

        sub = bus.session.declare_subscriber(bus.keys.mission("bench", "state"), on_sample)
        child = subprocess.run([sys.executable, __file__, "--role", "publisher", "--endpoint",
                                endpoint, "--messages", str(n), "--rate", str(rate)],
                               env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=300)
        sub.undeclare()
    assert child.returncode == 0
    lat.sort()
    return {"messages": n, "received": len(lat), "rate_hz": rate,
            "median_ms": statistics.median(lat), "p99_ms": lat[int(0.99 * (len(lat) - 1))],
            "max_ms": lat[-1]}


def _flight(bus: Bus, spec: MissionSpec, pids: dict[str, int]):
    """One mission through the running system: (wall s, CPU s per process, states heard, the
    submitter's outcome)."""
    # Counted as they come, not decoded: the submitter does what `flyalong submit` does (it
    # does not take the states at all).
    counted: list[int] = []
    sub = bus.session.declare_subscriber(
        bus.keys.mission(spec.id, "state"),
        lambda s, into=counted: into.append(len(lines(s.payload.to_bytes()))))
    before = {name: cpu_seconds(pid) for name, pid in pids.items()}
    started = time.perf_counter()
    out = submit(bus, spec)
    wall = time.perf_counter() - started
    time.sleep(0.2)  # the last block, on another key than the terminal event
    sub.undeclare()
    cpu = {name: round(cpu_seconds(pid) - before[name], 2) for name, pid in pids.items()}
    return wall, cpu, sum(counted), out


def mission_walls() -> dict:
    spec = load_mission(PAPER)
    spec = MissionSpec.model_validate({**spec.model_dump(exclude_none=True),
                                       "realtime_factor": float("inf")})
    def in_process_s() -> float:
        nonlocal local
        started = time.perf_counter()
        local = run_mission(spec)
        return time.perf_counter() - started

    local = None
    # In process before and after the distributed runs: the faster is the baseline (a load
    # spike on this shared machine slows one of them, and the ratio would flatter the bus).
    in_process_runs = [in_process_s()]
    walls, cpu, runs_s = {}, {}, {}
    # The same work as in process (plan, kinematics, collision), then the whole system with the
    # recorder and the viewer competing for the same two cores.
    for label, only in (("same_services", ("planner", "kinematics", "monitor", "collision")),
                        ("all_services", ())):
        system = System(only=only)
        system.start()
        try:
            pids = {**system.pids(), "submitter": os.getpid()}
            with system.bus() as bus:
                # Twice on the same system, the faster kept, as the in-process baseline is
                # (the first flight also builds each service's robot and collision world).
                runs = [_flight(bus, spec.model_copy(update={"id": f"{spec.id}-{n}"}), pids)
                        for n in (1, 2)]
            runs_s[label] = [round(r[0], 3) for r in runs]
            walls[label], cpu[label], states, out = min(runs, key=lambda r: r[0])
        finally:
            system.stop()
        assert out.event.kind == "completed" and local.summary.status == "completed"
    in_process_runs.append(in_process_s())
    in_process = min(in_process_runs)
    return {"in_process_s": in_process, "in_process_runs_s": in_process_runs,
            "distributed_s": walls["same_services"],
            "ratio": walls["same_services"] / in_process, "all_services_s": walls["all_services"],
            "all_ratio": walls["all_services"] / in_process, "states_received": states,
            "states_expected": local.summary.states, "cpu_s": cpu, "distributed_runs_s": runs_s,
            "load_average": os.getloadavg()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--role", default="bench")
    ap.add_argument("--endpoint")
    ap.add_argument("--messages", type=int, default=5000)
    ap.add_argument("--rate", type=float, default=1000.0)
    args = ap.parse_args()
    if args.role == "publisher":
        publisher(args.endpoint, args.messages, args.rate)
        return
    lat = latency(args.messages, args.rate)
    walls = mission_walls()
    print(f"state latency, process to process on loopback, {lat['received']}/{lat['messages']} "
          f"messages at {lat['rate_hz']:.0f} Hz:")
    print(f"  median {lat['median_ms']:.3f} ms   p99 {lat['p99_ms']:.3f} ms   max {lat['max_ms']:.3f} ms"
          "   (target: median < 1 ms)")
    print("paper mission wall time (real-time factor inf):")
    print(f"  in process   {walls['in_process_s']:.2f} s   (the faster of "
          + " and ".join(f"{x:.2f}" for x in walls["in_process_runs_s"]) + " s, before and after)")
    runs = walls["distributed_runs_s"]
    print(f"  distributed  {walls['distributed_s']:.2f} s   = {walls['ratio']:.2f}x in process: "
          "planner, kinematics, monitor, collision (the faster of "
          + " and ".join(f"{x:.2f}" for x in runs["same_services"]) + " s)")
    print(f"  distributed  {walls['all_services_s']:.2f} s   = {walls['all_ratio']:.2f}x in process "
          f"(target <= 1.3x): every service, {walls['states_received']}/{walls['states_expected']} "
          "states received (the faster of " + " and ".join(f"{x:.2f}" for x in runs["all_services"]) + " s)")
    for label, spent in walls["cpu_s"].items():
        print(f"  CPU s, {label}: " + ", ".join(f"{k} {v:.2f}" for k, v in spent.items())
              + f" (total {sum(spent.values()):.1f})")
    print("  load average at the end: " + " ".join(f"{x:.2f}" for x in walls["load_average"]))
    out = ROOT / "bench" / "results" / "bus.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"latency": lat, "mission": walls}, indent=2))
    print(f"written to {out.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
