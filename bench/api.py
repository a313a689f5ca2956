"""Mission-service figures, in one run, against the API as its own process (uvicorn) with this
bench playing the other services on a real Zenoh bus:

- submissions accepted per second (POST /missions, 8 concurrent clients), SQLite and PostgreSQL;
- SSE fan-out: 50 clients following one mission with `?states=10` while states flow at 100 Hz;
- latency from a MissionEvent published on the bus to an SSE client (median, p99), alone and
  during the fan-out.

Each figure twice in the same run: the API of this tree, and the baseline, the same API at
the commit before the group commit and the SSE fan-out (`--baseline`, a git revision, extracted
to a temporary folder; `--baseline none` skips it). The submitting clients are plain
`http.client` keep-alive connections, cheap beside httpx: on two cores the clients and the
API share the CPU, and the figure is the API's.

Prints a table and writes bench/results/api.json. Figures only, never pass/fail.

    python bench/api.py [--posts 1500] [--clients 50] [--seconds 10] [--no-postgres]
                        [--baseline REV|none]
"""

from __future__ import annotations

import argparse
import http.client
import io
import json
import os
import shutil
import statistics
import subprocess
import sys
import tarfile
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import httpx  # noqa: E402

from services.messages import (  # noqa: E402
    MissionEvent,
    RobotState,
    load_mission,
    mission_event,  # noqa: E402
)
from services.simulate import run_mission  # noqa: E402
from tests.support import sse_client  # noqa: E402
from tests.support.api_process import ApiProcess  # noqa: E402
from tests.support.missions import short_paper  # noqa: E402

PAPER = ROOT / "models" / "missions" / "paper-circle.yaml"
# The last commit before the group commit and the SSE fan-out (docs/decisions/0045).
BASELINE = "ed570e3"


def percentile(xs: list[float], p: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(p / 100 * (len(xs) - 1))))] if xs else float("nan")


def submissions(api: ApiProcess, posts: int, workers: int = 8) -> dict:
    counter = iter(range(posts))
    lock = threading.Lock()
    codes: list[int] = []
    body = json.dumps({"preset": "paper-circle"}).encode()
    headers = {"Content-Type": "application/json"}
    if api.token:
        headers["Authorization"] = f"Bearer {api.token}"

    def work() -> None:
        conn = http.client.HTTPConnection("127.0.0.1", api.port, timeout=60)
        try:
            while True:
                with lock:
                    i = next(counter, None)
                if i is None:
                    return
                conn.request("POST", "/missions", body=body, headers=headers)
                r = conn.getresponse()
                r.read()
                with lock:
                    codes.append(r.status)
        finally:
            conn.close()

    threads = [threading.Thread(target=work) for _ in range(workers)]
    cpu0 = api_cpu(api)
    start = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    took = time.perf_counter() - start
    return {"posts": posts, "clients": workers, "accepted": codes.count(202), "seconds": round(took, 3),
            "accepted_per_s": round(codes.count(202) / took, 1),
            "api_cpu_ms_per_post": round(1e3 * (api_cpu(api) - cpu0) / max(1, posts), 2)}


def api_cpu(api: ApiProcess) -> float:
    """CPU seconds the API process has used."""
    assert api.proc is not None
    fields = Path(f"/proc/{api.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def checkout(rev: str) -> Path:
    """The tree at `rev` in a temporary folder (with this tree's compiled module)."""
    where = Path(tempfile.mkdtemp(prefix="flyalong-bench-base-"))
    tar = subprocess.run(["git", "-C", str(ROOT), "archive", rev], check=True, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(tar)) as t:
        t.extractall(where, filter="data")
    for so in (ROOT / "services" / "native").glob("_native*.so"):
        shutil.copy2(so, where / "services" / "native" / so.name)
    return where


def running(api: ApiProcess, bus, mission_id: str) -> None:
    with api.client() as c:
        assert c.post("/missions", json={"preset": "paper-circle", "overrides": {"id": mission_id}}
                      ).status_code in (200, 202)
        bus.put(bus.keys.mission(mission_id, "events"),
                mission_event(mission_id, "running", "kinematics/bench", sim_time=0.0))
        deadline = time.monotonic() + 10
        while c.get(f"/missions/{mission_id}").json()["status"] != "running":
            if time.monotonic() > deadline:
                raise RuntimeError("the mission did not start")
            time.sleep(0.05)


def latency(api: ApiProcess, bus, mission_id: str, events: int, rate: float) -> dict:
    """Publish `events` MissionEvents at `rate`; one SSE client notes when each arrives."""
    got: list[float] = []
    ready = threading.Event()

    def listen() -> None:
        with api.client() as c, c.stream("GET", f"/missions/{mission_id}/events",
                                         timeout=httpx.Timeout(60, read=60)) as r:
            ready.set()
            for m in sse_client.read(r):
                if m.event != "message":
                    continue
                e = MissionEvent.model_validate_json(m.data)
                if e.detail.startswith("bench"):
                    got.append(time.time() - e.wall_time)
                    if len(got) >= events:
                        return

    t = threading.Thread(target=listen, daemon=True)
    t.start()
    ready.wait(10)
    time.sleep(0.5)
    for i in range(events):
        bus.put(bus.keys.mission(mission_id, "events"),
                mission_event(mission_id, "running", "kinematics/bench", sim_time=float(i),
                              detail=f"bench {i}"))
        time.sleep(1.0 / rate)
    t.join(timeout=30)
    ms = [x * 1e3 for x in got]
    return {"events": events, "received": len(ms),
            "median_ms": round(statistics.median(ms), 2) if ms else None,
            "p99_ms": round(percentile(ms, 99), 2), "max_ms": round(max(ms), 2) if ms else None}


def fan_out(api: ApiProcess, bus, mission_id: str, clients: int, seconds: float, payloads: list[bytes],
            rate: float = 100.0) -> tuple[dict, dict]:
    counts = [0] * clients
    stop = threading.Event()

    def follow(k: int) -> None:
        with api.client() as c, c.stream("GET", f"/missions/{mission_id}/events", params={"states": 10},
                                         timeout=httpx.Timeout(60, read=60)) as r:
            for m in sse_client.read(r):
                if m.event == "state":
                    counts[k] += 1
                if stop.is_set():
                    return

    threads = [threading.Thread(target=follow, args=(k,), daemon=True) for k in range(clients)]
    for t in threads:
        t.start()
    time.sleep(1.0)

    def publish() -> None:
        pub = bus.publisher(bus.keys.mission(mission_id, "state"))
        start = time.perf_counter()
        i = 0
        while not stop.is_set():
            delay = start + i / rate - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            pub._pub.put(payloads[i % len(payloads)])
            i += 1
        pub.close()

    p = threading.Thread(target=publish, daemon=True)
    p.start()
    time.sleep(0.5)
    base = list(counts)
    start = time.perf_counter()
    during = latency(api, bus, mission_id, events=int(seconds * 10), rate=10.0)
    took = time.perf_counter() - start
    per_client = [(c - b) / took for c, b in zip(counts, base, strict=True)]
    stop.set()
    p.join(timeout=5)
    return ({"clients": clients, "states_published_hz": rate, "asked_hz": 10, "seconds": round(took, 2),
             "per_client_states_per_s_median": round(statistics.median(per_client), 2),
             "per_client_states_per_s_min": round(min(per_client), 2),
             "per_client_states_per_s_max": round(max(per_client), 2),
             "total_states_per_s": round(sum(per_client), 1)}, during)


def streams(root: Path, clients: int, seconds: float, payloads: list[bytes]) -> dict:
    """SSE latency alone and during the fan-out, on an API of their own."""
    api = ApiProcess(f"sqlite:///{tempfile.mkdtemp(prefix='flyalong-bench-')}/api.db", root=root).start()
    out: dict = {}
    try:
        with api.bus() as bus:
            bus.token("kinematics", "bench")
            time.sleep(0.5)
            running(api, bus, "bench-latency")
            out["latency_idle"] = latency(api, bus, "bench-latency", 200, 20.0)
            running(api, bus, "bench-fan")
            out["fan_out"], out["latency_during_fan_out"] = fan_out(
                api, bus, "bench-fan", clients, seconds, payloads)
    finally:
        api.stop()
    return out


def table(results: dict) -> str:
    rows = [("figure", "baseline", "now")]
    runs = results["runs"]
    base, now = runs.get("baseline"), runs["now"]

    def cell(run: dict | None, path: tuple[str, ...], fmt: str) -> str:
        v: object = run
        for k in path:
            v = v.get(k) if isinstance(v, dict) else None
        return "-" if v is None else fmt.format(v)

    for name, path, fmt in [
            ("submissions accepted/s, SQLite, 8 clients", ("submissions", "sqlite", "accepted_per_s"), "{}"),
            ("  API CPU ms per POST", ("submissions", "sqlite", "api_cpu_ms_per_post"), "{}"),
            ("submissions accepted/s, PostgreSQL, 8 clients",
             ("submissions", "postgresql", "accepted_per_s"), "{}"),
            ("  API CPU ms per POST", ("submissions", "postgresql", "api_cpu_ms_per_post"), "{}"),
            ("event -> SSE, alone: median ms", ("latency_idle", "median_ms"), "{}"),
            ("event -> SSE, alone: p99 ms", ("latency_idle", "p99_ms"), "{}"),
            ("50 clients at ?states=10: states/s per client, median",
             ("fan_out", "per_client_states_per_s_median"), "{}"),
            ("  the same, least of the clients", ("fan_out", "per_client_states_per_s_min"), "{}"),
            ("  the same, most of the clients", ("fan_out", "per_client_states_per_s_max"), "{}"),
            ("event -> SSE during the fan-out: median ms", ("latency_during_fan_out", "median_ms"), "{}"),
            ("event -> SSE during the fan-out: p99 ms", ("latency_during_fan_out", "p99_ms"), "{}")]:
        rows.append((name, cell(base, path, fmt), cell(now, path, fmt)))
    width = [max(len(r[i]) for r in rows) for i in range(3)]
    return "\n".join(f"{r[0]:<{width[0]}}  {r[1]:>{width[1]}}  {r[2]:>{width[2]}}" for r in rows)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--posts", type=int, default=1500)
    ap.add_argument("--clients", type=int, default=50)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--no-postgres", action="store_true")
    ap.add_argument("--baseline", default=BASELINE, help="a git revision, or none")
    args = ap.parse_args()
    states: list[RobotState] = []
    run_mission(short_paper(load_mission(PAPER), rate_hz=200.0), [states.append])
    payloads = [s.model_dump_json().encode() for s in states[:500]]
    trees = {"now": ROOT}
    if args.baseline != "none":
        trees = {"baseline": checkout(args.baseline), "now": ROOT}
    results: dict = {"baseline_commit": None if args.baseline == "none" else args.baseline,
                     "load_average_before": list(os.getloadavg()), "runs": {}}
    servers = []
    if not args.no_postgres:
        from tests.support.postgres import PostgresServer

        pg = PostgresServer().start()
        servers.append(pg)
    try:
        for label, root in trees.items():
            run: dict = {"submissions": {}}
            backends = {"sqlite": None}
            if servers:
                backends["postgresql"] = servers[0].new_database()
            for name, url in backends.items():
                api = ApiProcess(url or f"sqlite:///{tempfile.mkdtemp(prefix='flyalong-bench-')}/api.db",
                                 root=root, FLYALONG_API_MAX_WAITING="1000000").start()
                try:
                    submissions(api, 30)  # warm: the first robot load, the connection pool
                    run["submissions"][name] = submissions(api, args.posts)
                finally:
                    api.stop()
            run.update(streams(root, args.clients, args.seconds, payloads))
            results["runs"][label] = run
    finally:
        for s in servers:
            s.stop()
        for label, root in trees.items():
            if label != "now":
                shutil.rmtree(root, ignore_errors=True)
    results["load_average_after"] = list(os.getloadavg())
    print(json.dumps(results, indent=2))
    print()
    print(table(results))
    print(f"load average before / after: {results['load_average_before']} / {results['load_average_after']}")
    out = ROOT / "bench" / "results" / "api.json"
    out.write_text(json.dumps(results, indent=2) + "\n")
    print(f"written to {out.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
