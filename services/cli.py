"""The `flyalong` command."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from services.messages import MissionFileError, load_mission


def _simulate(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from services.simulate import describe, simulate_to

    spec = load_mission(args.mission)
    out = Path(args.out) if args.out else Path("runs") / spec.id
    bar = None
    if not args.quiet:
        bar = tqdm(total=0.0, unit="s", unit_scale=False, desc=spec.id, dynamic_ncols=True,
                   bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} s sim "
                              "[{elapsed}<{remaining}]")

    def progress(t: float, total: float) -> None:
        assert bar is not None
        bar.total = total
        bar.n = t
        bar.refresh()

    try:
        result = simulate_to(spec, out, plots=not args.no_plots,
                             progress=progress if bar is not None else None)
    finally:
        if bar is not None:
            bar.close()
    for line in describe(result.summary):
        print(line)
    print(f"results in {out}/ (states.csv, summary.json, plan.json"
          f"{', joints.png, base_drift.png, tracking.png, path.png' if not args.no_plots else ''})")
    return 0 if result.summary.verdict == "completed" else 1


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="flyalong", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("simulate", help="run a mission in this process (no bus) and write results")
    s.add_argument("mission", help="mission file (YAML or JSON)")
    s.add_argument("--out", help="output folder (default runs/<mission id>)")
    s.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=_simulate)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except MissionFileError as err:
        print(f"flyalong: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("flyalong: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
