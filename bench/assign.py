"""What sharing missions between instances costs per message (services.bus.assign), in one
run: `decide` for a mission this instance holds (every state of its missions pays it in the
collision check and the recorder), for another instance's mission (every state of the others'
missions), and `owner` alone, for 1, 3 and 10 live instances. The baseline in the same run is
a plain dict lookup (what a message costs at least to be sorted by mission).

Prints a table and writes bench/results/assign.json. Figures only, never pass/fail.

    python bench/assign.py [--calls 200000]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from functools import partial
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from services.bus.assign import Assigner, Decision, owner  # noqa: E402


def per_call(fn, calls: int) -> float:
    """µs per call, best of 3."""
    best = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - start) / calls)
    return best * 1e6


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--calls", type=int, default=200_000)
    args = ap.parse_args()
    table = {"dict lookup (baseline)": per_call(lambda d={"m": 1}: d.get("m"), args.calls)}
    for n in (1, 3, 10):
        live = [f"host-{i}" for i in range(n)]
        a = Assigner(live[0], now=0.0)
        for i in live:
            a.join(i, 0.0)
        mine = next(f"m{i}" for i in range(1000) if owner(f"m{i}", live) == live[0])
        a.decide(mine, 10.0)
        while a.decide(mine, 11.0) is not Decision.GO:
            pass
        table[f"decide, held here, {n} instances"] = per_call(partial(a.decide, mine, 12.0),
                                                              args.calls)
        if n > 1:
            theirs = next(f"t{i}" for i in range(1000) if owner(f"t{i}", live) != live[0])
            table[f"decide, another's, {n} instances"] = per_call(partial(a.decide, theirs, 12.0),
                                                                  args.calls // 4)
        table[f"owner, {n} instances"] = per_call(partial(owner, "mission-1", live), args.calls // 4)
    width = max(map(len, table))
    for name, us in table.items():
        print(f"{name:<{width}}  {us:7.2f} µs")
    out = ROOT / "bench" / "results" / "assign.json"
    out.write_text(json.dumps({"machine": platform.platform(), "python": platform.python_version(),
                               "us_per_call": table}, indent=2) + "\n")
    print(f"wrote {out.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
