"""The `flyalong` command."""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

from services.api.config import ApiConfigError
from services.bus.config import BusConfigError
from services.bus.session import BusUnreachable
from services.messages import MissionFileError, load_mission
from services.recorder.recording import RecordingError
from services.registry import SERVICES
from services.settings import Settings, SettingsError
from services.signals import stop_on_signals


def _simulate(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from services.simulate import describe, simulate_to

    spec = load_mission(args.mission)
    out = Path(args.out) if args.out else Path("runs") / spec.id
    bar = None
    if not args.quiet:
        # disable=None: no bar where stderr is no terminal (a log would get every redraw)
        bar = tqdm(total=0.0, unit="s", unit_scale=False, desc=spec.id, dynamic_ncols=True, disable=None,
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
    print(f"results in {out}/ ({', '.join(result.written)})")
    code = result.exit_code
    if code == 2 and result.summary.failure is not None:
        print(f"flyalong: error: {args.mission}: {result.summary.failure.detail}", file=sys.stderr)
    return code


def _sweep(args: argparse.Namespace) -> int:
    """`flyalong sweep`: exit 0 once every run was executed, whatever its verdict (the pass
    rate, the last line, says how they went); 1 if some run could not be executed (timed out
    or crashed after its retries: `--rerun-failed`); 2 a bad sweep file; 4 with
    `--require-pass` when some run did not pass."""
    from services.sweep_cli import run_sweep_command

    return run_sweep_command(args)


def _service(args: argparse.Namespace) -> int:
    from services.bus.runner import run_service
    from services.registry import service_class
    from services.shared_models import attach_catalog
    from services.supervisor import follow_supervisor

    follow_supervisor()  # started by `flyalong up`: die with it
    if args.name not in SERVICES:
        print(f"flyalong: error: service: unknown service {args.name!r} "
              f"(known: {', '.join(SERVICES)})", file=sys.stderr)
        return 2
    # Specs come from the network: robots and targets are registered names, by digest.
    return run_service(service_class(args.name), on_open=attach_catalog)


# Packages that add subcommands of their own: each has a `cli.register(subparsers)`.
EXTENSIONS: tuple[str, ...] = ("services.recorder", "services.viewer")


def _load_for_submit(args: argparse.Namespace):
    spec = load_mission(args.mission)
    update: dict = {}
    if args.id:
        update["id"] = args.id
    if args.rtf is not None:
        update["realtime_factor"] = args.rtf
    if update:
        from services.messages import MissionSpec

        spec = MissionSpec.model_validate({**spec.model_dump(exclude_none=True), **update})
    return spec


def _submit(args: argparse.Namespace) -> int:
    import signal
    import threading

    from services.bus import Bus
    from services.client import NotRunning, describe_event, submit
    from services.kinematics import exit_code

    spec = _load_for_submit(args)
    interrupted = threading.Event()
    if threading.current_thread() is threading.main_thread():
        # Ctrl-C asks for the mission to be cancelled, then follows it to its end.
        stop_on_signals(interrupted, (signal.SIGINT,))
    with Bus() as bus:
        try:
            out = submit(bus, spec, on_event=lambda e: print(describe_event(e), flush=True),
                         timeout=args.timeout, cancel_when=interrupted.is_set)
        except NotRunning as err:
            print(f"flyalong: error: {err}", file=sys.stderr)
            return 3
    e = out.event
    if out.summary is not None:
        from services.simulate import describe

        for line in describe(out.summary):
            print(line)
    elif e.kind != "completed":
        print(f"{e.kind.upper()} ({e.reason}): {e.detail}; collision verdict: "
              f"{(e.verdict or 'unchecked').upper()}")
    if e.kind == "failed" and e.reason == "invalid":
        print(f"flyalong: error: {e.detail}", file=sys.stderr)
        return 2
    return exit_code(e.kind, e.verdict)


def _cancel(args: argparse.Namespace) -> int:
    from services.bus import Bus
    from services.client import NotRunning, cancel_and_follow, describe_event

    with Bus() as bus:
        try:
            e = cancel_and_follow(bus, args.mission, args.reason or "", timeout=args.timeout)
        except NotRunning as err:
            print(f"flyalong: error: {err}", file=sys.stderr)
            return 3
    if e is None:
        print(f"flyalong: error: mission {args.mission} did not end within {args.timeout:g} s "
              "(is it running?)", file=sys.stderr)
        return 3
    print(describe_event(e))
    return 0 if e.kind == "cancelled" else 1


def _watch(args: argparse.Namespace) -> int:
    import signal
    import threading

    from services.bus import Bus, Received
    from services.client import describe_item

    stop = threading.Event()
    stop_on_signals(stop, (signal.SIGTERM,))
    with Bus() as bus:
        key = bus.keys.one_mission(args.mission) if args.mission else bus.keys.all_missions("**")
        inbox = bus.subscribe(key)
        print(f"watching {key} (Ctrl-C to stop)", flush=True)
        last_state: dict[str, float] = {}
        try:
            while not stop.is_set():
                item = inbox.get(timeout=0.2)
                if item is None:
                    continue
                if item.key.endswith(("/state", "/clearance")) and not args.all_states:
                    # At most `--rate` a second per mission and stream: a person reads this.
                    now = time.monotonic()
                    if now - last_state.get(item.key, 0.0) < 1.0 / args.rate:
                        continue
                    last_state[item.key] = now
                    item = Received(item.key, item.payload.rsplit(b"\n", 1)[-1])  # a block's newest
                line = describe_item(bus, item)
                if line:
                    print(line, flush=True)
        except KeyboardInterrupt:
            pass
    return 0


def _up(args: argparse.Namespace) -> int:
    import signal

    from services.bus import load_config
    from services.registry import NAMES
    from services.supervisor import Supervisor

    only = tuple(x.strip() for x in args.only.split(",") if x.strip()) if args.only else NAMES
    if args.foxglove and "foxglove" not in only:
        only = (*only, "foxglove")
    unknown = [x for x in only if x not in SERVICES]
    if unknown:
        print(f"flyalong: error: --only: unknown service {unknown[0]!r} (known: {', '.join(SERVICES)})",
              file=sys.stderr)
        return 2
    sup = Supervisor(load_config(), services=only)
    stop_on_signals(sup.stop, (signal.SIGTERM,))
    try:
        instances = sup.up()
    except RuntimeError as err:
        print(f"flyalong: error: {err}", file=sys.stderr)
        return 1
    try:
        print("Flyalong is up; bus: " + ", ".join(sup.config.connect)
              + f" (prefix {sup.config.prefix})", flush=True)
        for line in sup.table():
            print("  " + line, flush=True)
        if "viewer" in sup.services and not sup.children["viewer"].down:
            from services.viewer.config import load_viewer_config

            print(f"viewer: {load_viewer_config().url}", flush=True)
        if "api" in sup.services and not sup.children["api"].down:
            from services.api.config import load_api_config

            print(f"api: {load_api_config().url}", flush=True)
            print(f"dashboard: {load_api_config().url}/  (open it in a browser)", flush=True)
        if "foxglove" in sup.services and not sup.children["foxglove"].down:
            from services.foxglove_live.config import load_foxglove_config

            print(f"foxglove: {load_foxglove_config().url}", flush=True)
        del instances
        if args.submit:
            import threading

            threading.Thread(target=_submit_in_background, args=(args.submit,), daemon=True).start()
        print("Ctrl-C stops everything.", flush=True)
        sup.watch()
    except KeyboardInterrupt:
        pass
    finally:
        print("stopping ...", flush=True)
        sup.down()
        print("stopped.", flush=True)
    return 0


def _submit_in_background(mission: str) -> None:
    ns = argparse.Namespace(mission=mission, id=None, rtf=None, timeout=None)
    try:
        code = _submit(ns)
        print(f"(mission ended with exit code {code}; the system stays up)", flush=True)
    except MissionFileError as err:
        print(f"flyalong: error: {err}", file=sys.stderr, flush=True)


def _router(args: argparse.Namespace) -> int:
    import threading

    from services.bus import Bus, load_config

    config = load_config()
    if Settings.from_env().ZENOH_LISTEN is None:
        config = replace(config, listen=(args.listen,))
    config = replace(config, mode="router", connect=())
    stop = threading.Event()
    stop_on_signals(stop)
    with Bus(config):
        print(f"zenoh router listening on {', '.join(config.listen)}", flush=True)
        stop.wait()
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="flyalong", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("simulate", help="run a mission in this process (no bus) and write results")
    s.add_argument("mission", help="mission file (YAML or JSON)")
    s.add_argument("--out", help="output folder (default runs/<mission id>)")
    s.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    s.add_argument("--quiet", action="store_true", help="no progress bar (none without a terminal)")
    s.set_defaults(func=_simulate)

    s = sub.add_parser("sweep", help="a parameter sweep of a mission, each run a Ray task (docs/sweeps.md)")
    s.add_argument("sweep", nargs="?", help="sweep file (YAML or JSON)")
    s.add_argument("--rerun-failed", metavar="SWEEP_ID",
                   help="run again the runs of a stored sweep that were not executed (error, interrupted)")
    s.add_argument("--dry-run", action="store_true", help="print each run's dispersed values; run nothing")
    s.add_argument("--id", help="sweep id to use (default <file id>-<8 hex>)")
    s.add_argument("--seed", type=int, help="master seed instead of the file's")
    s.add_argument("--runs", type=int, help="run count instead of the file's")
    s.add_argument("--record", choices=("all", "failed", "none"),
                   help="whose recordings to write instead of the file's `record` (default failed)")
    s.add_argument("--timeout", type=float, help="seconds per run attempt, instead of the file's")
    s.add_argument("--workers", type=int, help="CPUs of the local Ray instance (default: all)")
    s.add_argument("--no-bus", action="store_true", help="do not publish the runs on the bus")
    s.add_argument("--require-pass", action="store_true", help="exit 4 unless every run passed")
    s.add_argument("--quiet", action="store_true", help="no progress bar (none without a terminal)")
    s.set_defaults(func=_sweep)

    s = sub.add_parser("service", help=f"run one service ({', '.join(SERVICES)})")
    s.add_argument("name")
    s.set_defaults(func=_service)

    s = sub.add_parser("up", help="start every service on this machine; Ctrl-C stops them")
    s.add_argument("--submit", metavar="MISSION", help="submit this mission once all are up")
    s.add_argument("--only", metavar="A,B", help="start only these services (default: all but foxglove)")
    s.add_argument("--foxglove", action="store_true",
                   help="also serve the live Foxglove view (ws://127.0.0.1:8765, FLYALONG_FOXGLOVE_PORT)")
    s.set_defaults(func=_up)

    s = sub.add_parser("submit", help="publish a mission and follow it to its end")
    s.add_argument("mission", help="mission file (YAML or JSON)")
    s.add_argument("--id", help="mission id to use instead of the file's")
    s.add_argument("--rtf", type=float, help="real-time factor (1 = wall clock, inf = flat out)")
    s.add_argument("--timeout", type=float, help="give up after this many seconds")
    s.set_defaults(func=_submit)

    s = sub.add_parser("cancel", help="stop a running mission (it ends `cancelled`)")
    s.add_argument("mission", help="mission id")
    s.add_argument("--reason", help="why (kept with the mission)")
    s.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for it to end")
    s.set_defaults(func=_cancel)

    s = sub.add_parser("watch", help="print what flows on the bus")
    s.add_argument("mission", nargs="?", help="only this mission id")
    s.add_argument("--rate", type=float, default=2.0,
                   help="states (and clearances) printed per second per mission")
    s.add_argument("--all-states", action="store_true", help="print every state and clearance")
    s.set_defaults(func=_watch)

    s = sub.add_parser("router", help="run a Zenoh router (for several hosts)")
    s.add_argument("--listen", default="tcp/0.0.0.0:7447", help="endpoint to listen on")
    s.set_defaults(func=_router)

    import importlib
    import importlib.util

    for ext in EXTENSIONS:
        try:
            found = importlib.util.find_spec(f"{ext}.cli") is not None
        except ModuleNotFoundError:
            found = False
        if found:
            importlib.import_module(f"{ext}.cli").register(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except MissionFileError as err:
        print(f"flyalong: error: {err}", file=sys.stderr)
        return 2
    except (BusConfigError, ApiConfigError, SettingsError) as err:
        print(f"flyalong: error: {err}", file=sys.stderr)
        return 2
    except BusUnreachable as err:
        print(f"flyalong: error: {err}", file=sys.stderr)
        return 3
    except (OSError, RecordingError) as err:  # results or a recording that cannot be written
        print(f"flyalong: error: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("flyalong: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
