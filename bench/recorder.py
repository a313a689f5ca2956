"""Recorder throughput: messages per second it sustains, beside the stream of a 1 kHz mission.

A 1 kHz mission here is the paper mission with a RobotState every control step (1000 states/s)
and a Clearance for each (so 2000 messages/s on the bus). The messages are real: states of the
paper mission's first seconds, each with its clearance from the collision checker.

1. core: the recorder's core (services.recorder.archive.Archive: MCAP with its Foxglove
   channels, and the CSV text log) fed the payloads as fast as it takes them, no bus (CPU
   time of this thread, the best of --repeat): the sustained rate over the stream of states
   and clearances (as the bus figure below), and apart from it what a mission costs once (its
   open: the robot's meshes and frame tree; its close: summary, footer, fsync);
2. bus: the recorder service as its own process (`flyalong service recorder`), the stream
   published as fast as this process can over Zenoh on loopback; the recorder's rate is the
   count over the span of its own receipt times (each message's MCAP publish time).

Prints a table and writes bench/results/recorder.json. Figures only: nothing passes or fails.

    python bench/recorder.py [--seconds 4] [--repeat 7]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import zenoh

from services.bus import Bus, BusConfig
from services.kinematics import Simulation
from services.messages import ENCODING, MissionSpec, encode, load_mission, mission_event
from services.planner import plan_mission
from services.recorder.archive import Archive
from services.recorder.reading import read_all, verify
from services.recorder.recording import CHUNK_SIZE, FOXGLOVE_RATE_HZ
from services.simulate.pipeline import clearance_checker

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "models" / "missions" / "paper-circle.yaml"
STATE_RATE = 1000.0  # the 1 kHz mission's state stream
TARGET = 20  # x the state stream


def stream(seconds: float) -> tuple[MissionSpec, list[tuple[str, bytes]]]:
    """(topic, payload) of the first `seconds` of the paper mission at 1000 states/s."""
    base = load_mission(PAPER)
    spec = MissionSpec.model_validate({**base.model_dump(exclude_none=True), "id": "bench-1khz",
                                       "state_rate_hz": STATE_RATE})
    robot, plan = plan_mission(spec)
    checker, _ = clearance_checker(spec, robot)
    sim = Simulation(plan, robot)
    out: list[tuple[str, bytes]] = [
        ("spec", encode(spec)), ("plan", encode(plan)),
        ("events", encode(mission_event(spec.id, "running", "bench", sim_time=0.0)))]
    for state in sim.states():
        if state.t > seconds:
            break
        out.append(("state", encode(state)))
        if checker is not None:
            out.append(("clearance", encode(checker.check(state))))
    return spec, out


def core(spec: MissionSpec, messages: list[tuple[str, bytes]], repeat: int,
         foxglove_rate_hz: float | None = FOXGLOVE_RATE_HZ) -> dict:
    """The Archive fed every message as fast as it takes them (CPU time of this thread, the best
    of `repeat`), in three parts: the mission's head (spec, plan, first event: the robot's
    meshes and frame tree, the planned path), the stream of states and clearances (the
    sustained rate, `msgs_per_s`), and the close (summary, footer, fsync)."""
    head = next(i for i, (t, _) in enumerate(messages) if t in ("state", "clearance"))
    best = {"open": float("inf"), "stream": float("inf"), "close": float("inf"),
            "whole": float("inf")}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeat):
            archive = Archive(Path(tmp) / str(i), foxglove_rate_hz=foxglove_rate_hz)
            keys = [(archive.keys.mission(spec.id, t), p) for t, p in messages]
            t0 = time.thread_time()  # CPU time of this thread, as the other benches
            for key, payload in keys[:head]:
                archive.receive(key, payload)
            t1 = time.thread_time()
            for key, payload in keys[head:]:
                archive.receive(key, payload)
            t2 = time.thread_time()
            archive.close_all()
            t3 = time.thread_time()
            for part, took in (("open", t1 - t0), ("stream", t2 - t1), ("close", t3 - t2),
                               ("whole", t3 - t0)):
                best[part] = min(best[part], took)
    stream = len(messages) - head
    states = sum(1 for t, _ in messages if t == "state")
    return {"messages": len(messages), "states": states, "stream_messages": stream,
            "msgs_per_s": stream / best["stream"], "us_per_msg": 1e6 * best["stream"] / stream,
            "open_ms": 1e3 * best["open"], "close_ms": 1e3 * best["close"],
            "whole_msgs_per_s": len(messages) / best["whole"]}


def choices(spec: MissionSpec, messages: list[tuple[str, bytes]], repeat: int) -> list[dict]:
    """One Recording (MCAP + Foxglove channels + CSV), as the recorder writes it, with each
    compression (zstd at a few levels, lz4, none) and chunk size: msg/s and file size. The
    recorder's choice (zstd level ZSTD_LEVEL with its ZSTD_HASH_LOG, CHUNK_SIZE chunks) is the
    baseline, first; then zstd at that level with the level's own hash table."""
    import mcap.writer
    from mcap.writer import CompressionType

    from services.recorder.mcap_writer import ZSTD_HASH_LOG, ZSTD_LEVEL, KeptZstd
    from services.recorder.recording import Recording

    kept = mcap.writer.zstandard
    own = None  # a level's own hash table
    codecs = [("zstd", CompressionType.ZSTD, ZSTD_LEVEL, ZSTD_HASH_LOG),
              ("zstd", CompressionType.ZSTD, ZSTD_LEVEL, own)]
    codecs += [("zstd", CompressionType.ZSTD, level, own) for level in (3, -1) if level != ZSTD_LEVEL]
    codecs += [("lz4", CompressionType.LZ4, None, None), ("none", CompressionType.NONE, None, None)]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        warm = Recording(Path(tmp) / "warm.mcap", spec.id)  # the first one loads the robot's files
        for topic, payload in messages:
            warm.write(topic, payload)
        warm.close()
        try:
            for name, compression, level, hash_log in codecs:
                if level is not None:
                    mcap.writer.zstandard = KeptZstd(level, hash_log)
                sizes = [64 * 1024, 256 * 1024, 1024 * 1024]
                for chunk in [CHUNK_SIZE, *(c for c in sizes if c != CHUNK_SIZE)]:
                    best, size = 0.0, 0
                    for i in range(repeat):
                        path = Path(tmp) / f"{name}{level}-{chunk}-{i}.mcap"
                        started = time.thread_time()
                        rec = Recording(path, spec.id, text_log=path.with_suffix(".csv"),
                                        chunk_size=chunk, compression=compression)
                        for topic, payload in messages:
                            rec.write(topic, payload)
                        rec.close()
                        best = max(best, len(messages) / (time.thread_time() - started))
                        size = path.stat().st_size
                    rows.append({"compression": name, "level": level, "hash_log": hash_log,
                                 "chunk_kib": chunk // 1024, "msgs_per_s": best,
                                 "mib": size / 2**20})
        finally:
            mcap.writer.zstandard = kept
    return rows


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def finished(directory: Path) -> bool:
    for path in directory.glob("*.mcap"):
        try:
            verify(path)
            return True
        except Exception:  # noqa: BLE001 - not finished yet
            pass
    return False


def over_bus(spec: MissionSpec, messages: list[tuple[str, bytes]]) -> dict:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "FLYALONG_ZENOH_CONNECT": endpoint, "FLYALONG_RECORDINGS": tmp,
               "PYTHONPATH": str(ROOT)}
        config = BusConfig(connect=(endpoint,))
        with Bus(config.seed()) as bus:
            proc = subprocess.Popen([sys.executable, "-m", "services.cli", "service", "recorder"],
                                    env=env, cwd=ROOT, stderr=subprocess.DEVNULL)
            try:
                deadline = time.monotonic() + 30
                while not bus.alive("recorder", timeout=0.5):
                    if time.monotonic() > deadline or proc.poll() is not None:
                        raise RuntimeError("the recorder did not come up")
                keys = [(bus.keys.mission(spec.id, t), p) for t, p in messages]
                publishers = {k: bus.session.declare_publisher(  # as the services publish
                    k, encoding=zenoh.Encoding(ENCODING), congestion_control=zenoh.CongestionControl.BLOCK)
                    for k in {k for k, _ in keys}}
                time.sleep(0.5)
                started = time.perf_counter()
                for key, payload in keys:
                    publishers[key].put(payload)
                pub_wall = time.perf_counter() - started
                bus.put(bus.keys.mission(spec.id, "events"),
                        mission_event(spec.id, "completed", "bench", verdict="unchecked"))
                for p in publishers.values():
                    p.undeclare()
                # The recorder finishes the file itself once it has taken everything in and the
                # mission is over (docs/recording.md): wait for that, however long it takes.
                deadline = time.monotonic() + 300
                while time.monotonic() < deadline and not finished(Path(tmp)):
                    time.sleep(0.2)
            finally:
                proc.send_signal(signal.SIGTERM)  # finishes the file
                proc.wait(timeout=30)
        files = list(Path(tmp).glob("*.mcap"))
        recorded, _ = read_all(files[0])
    bus_msgs = [m for m in recorded if not m.topic.startswith("/")]
    # The sustained rate: over the stream of states and clearances, from the first to the last
    # receipt (the spec before them costs a one-off robot load in a fresh process).
    stream_stamps = [m.publish_time for m in bus_msgs if m.topic.endswith(("/state", "/clearance"))]
    span = (max(stream_stamps) - min(stream_stamps)) / 1e9
    return {"published": len(keys), "recorded": len(bus_msgs) - 1,  # less the completed event
            "publisher_msgs_per_s": len(keys) / pub_wall,
            "recorder_msgs_per_s": (len(stream_stamps) - 1) / span if span else float("inf")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=4.0, help="simulated seconds of the stream")
    ap.add_argument("--repeat", type=int, default=7,
                    help="core runs (the best is reported: a load spike on a shared machine spans a few)")
    args = ap.parse_args()
    spec, messages = stream(args.seconds)
    c = core(spec, messages, args.repeat)
    every = core(spec, messages, args.repeat, foxglove_rate_hz=None)
    options = choices(spec, messages, args.repeat)
    b = over_bus(spec, messages)
    mission_rate = STATE_RATE * (2 if any(t == "clearance" for t, _ in messages) else 1)
    print(f"1 kHz mission: {STATE_RATE:.0f} states/s ({mission_rate:.0f} messages/s with clearances); "
          f"target >= {TARGET}x the state stream = {TARGET * STATE_RATE:,.0f} messages/s")
    print(f"{'path':<22} {'messages':>9} {'msgs/s':>10} {'x states':>9} {'x mission':>10}")
    for name, rate, n in ((f"core (tf {FOXGLOVE_RATE_HZ:g} Hz)", c["msgs_per_s"], c["stream_messages"]),
                          ("core, with open+close", c["whole_msgs_per_s"], c["messages"]),
                          ("core (tf every state)", every["msgs_per_s"], every["stream_messages"]),
                          (f"bus (tf {FOXGLOVE_RATE_HZ:g} Hz)", b["recorder_msgs_per_s"], b["recorded"])):
        print(f"{name:<22} {n:>9} {rate:>10,.0f} {rate / STATE_RATE:>8.1f}x {rate / mission_rate:>9.1f}x")
    print(f"core: {c['us_per_msg']:.1f} us per message of the stream (MCAP + Foxglove channels "
          f"+ CSV); once per mission: open {c['open_ms']:.1f} ms (the robot's meshes and frame "
          f"tree, the planned path), close {c['close_ms']:.1f} ms (summary, footer, fsync)")
    print("bus: "
          f"publisher sent {b['publisher_msgs_per_s']:,.0f} msgs/s, recorder kept "
          f"{b['recorded']} of {b['published']}")
    base = options[0]["msgs_per_s"]
    print(f"one Recording, by compression and chunk size (CPU time; baseline the recorder's, "
          f"zstd {options[0]['level']} h{options[0]['hash_log']} {options[0]['chunk_kib']} KiB; "
          "h: 2^h entries in its hash table):")
    for o in options:
        codec = o["compression"] + (f" {o['level']}" if o["level"] is not None else "")
        if o["compression"] == "zstd":
            codec += f" h{o['hash_log']}" if o["hash_log"] is not None else " h-own"
        print(f"  {codec:<14} {o['chunk_kib']:>5} KiB {o['msgs_per_s']:>9,.0f} msgs/s "
              f"({o['msgs_per_s'] / base:.2f}x)  {o['mib']:.2f} MiB")
    out = ROOT / "bench" / "results" / "recorder.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"state_rate_hz": STATE_RATE, "mission_msgs_per_s": mission_rate,
                               "target_msgs_per_s": TARGET * STATE_RATE, "foxglove_rate_hz": FOXGLOVE_RATE_HZ,
                               "core": c, "core_tf_every_state": every, "bus": b,
                               "choices": options,
                               "python": platform.python_version(),
                               "machine": platform.machine()}, indent=2))
    print(f"written to {out.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
