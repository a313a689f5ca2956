"""Every `FLYALONG_*` environment variable, one typed field each: the one place they are read.

`Settings.from_env()` reads this process's environment afresh at each call (a variable set
since, by a test or a service, is seen: nothing is cached); `Settings.from_env(env)` reads the
mapping given instead (a child's environment, a test's). A value that is not of its type raises
SettingsError naming the variable; the loaders (`services.bus.config`, `services.api.config`,
...) turn it into their own error and check what needs more than the type (a usable key
prefix, a config file's keys).

`python -m services.settings [NAME ...]` prints the table of docs/configuration.md (or of those
fields); `--write` rewrites every block of the docs from `<!-- settings:begin NAME ... -->` (no
names: every field) to `<!-- settings:end -->`, and a test fails when one is stale.
"""

from __future__ import annotations

import argparse
import os
import re
from collections.abc import Iterable, Mapping
from contextvars import ContextVar
from functools import lru_cache
from pathlib import Path
from types import NoneType, UnionType
from typing import Annotated, Any, Literal, Union, get_args, get_origin

from pydantic import AfterValidator, BeforeValidator, Field, SecretStr, ValidationError
from pydantic.fields import FieldInfo
from pydantic_core import ErrorDetails, PydanticUseDefault
from pydantic_settings import BaseSettings, EnvSettingsSource, PydanticBaseSettingsSource, SettingsConfigDict

PREFIX = "FLYALONG_"
ROOT = Path(__file__).resolve().parents[1]


class SettingsError(ValueError):
    """A variable whose value is not of its type; the message names the variable."""


def _empty_is_unset(value: Any) -> Any:
    if value == "":
        raise PydanticUseDefault()
    return value


def _port(value: Any) -> Any:
    try:
        port = int(value)
    except ValueError:
        raise ValueError(f"expected a port number, got {value!r}") from None
    if not 0 <= port <= 65535:
        raise ValueError(f"{port} is not a port number (0-65535; 0: any free one)")
    return port


# Before-validators run last-listed first: the empty check sees the text before the port rule.
Unset = BeforeValidator(_empty_is_unset)
Port = Annotated[int, BeforeValidator(_port), Unset]
Folder = Annotated[Path, AfterValidator(Path.expanduser)]
AtLeastOne = Annotated[int, Field(ge=1), Unset]
ZenohMode = Literal["peer", "client", "router"]


def _nice(service: str, default: int) -> Any:
    return Field(None, description=f"added to the {service} process's nice value, a whole number "
                                   f"(another value: a warning, and {default}); unset: {default}")


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix=PREFIX, case_sensitive=True, frozen=True)

    # The bus (services/bus/config.py; docs/keyspace.md, docs/security.md).
    ZENOH_MODE: ZenohMode | None = Field(
        None, description="the process's part on the bus: `peer` (every process on one machine), "
                          "`client` of a router (across hosts) or `router`; unset: the config "
                          "file's `mode`, else `peer`")
    ZENOH_LISTEN: str | None = Field(
        None, description="comma-separated endpoints to listen on (set but empty: none); unset: the "
                          "config file's, else `tcp/127.0.0.1:0` for a peer (a port of its own), "
                          "none for a client")
    ZENOH_CONNECT: str | None = Field(
        None, description="comma-separated endpoints to connect to (set but empty: none); unset: "
                          "the config file's, else `tcp/127.0.0.1:7447`, where `flyalong up` listens")
    PREFIX: str | None = Field(
        None, description="the first chunk of every key, for several deployments on one bus; "
                          "unset: the config file's, else `flyalong`")
    CONFIG: Annotated[Folder | None, Unset] = Field(
        None, description="a YAML or JSON file with `mode`, `listen`, `connect`, `prefix` and "
                          "`zenoh` (raw Zenoh keys: TLS, access control, deploy/bus/); "
                          "FLYALONG_ZENOH_MODE, _LISTEN, _CONNECT and FLYALONG_PREFIX win over it")
    ZENOH_USER: Annotated[str | None, Unset] = Field(
        None, description="the username at a router that asks for one, with "
                          "FLYALONG_ZENOH_PASSWORD (docs/security.md)")
    ZENOH_PASSWORD: Annotated[SecretStr | None, Unset] = Field(
        None, description="FLYALONG_ZENOH_USER's password (kept out of config files: a secret "
                          "belongs to the process, not the folder)")

    # The API (services/api/config.py; docs/api.md).
    API_HOST: Annotated[str, Unset] = Field(
        "127.0.0.1", description="the address the API listens on (`127.0.0.1`: this machine only; "
                                 "`0.0.0.0`: every interface)")
    API_PORT: Port = Field(8000, description="the API's port (0: any free one, the API says which)")
    API_TOKEN: Annotated[SecretStr | None, Unset] = Field(
        None, description="when set, every request but `/health` and the dashboard's page needs "
                          "`Authorization: Bearer <token>`; the dashboard sends it as the "
                          "`flyalong_token` cookie (SameSite=Strict), which counts the same")
    API_MAX_BODY: AtLeastOne = Field(1 << 20, description="bytes a request body may have (more: 413)")
    API_MAX_WAITING: AtLeastOne = Field(
        32, description="missions accepted but not yet running; beyond: 429")
    API_RETRY_AFTER: AtLeastOne = Field(5, description="seconds, in a 429's `Retry-After`")
    DATA: Annotated[Folder, Unset] = Field(
        Path("var"), description="the folder of the API's SQLite database (`flyalong.db`), its "
                                 "generated plots, the uploaded robots and the models fetched "
                                 "from other hosts (`model-cache/<digest>`)")
    DATABASE_URL: Annotated[str | None, Unset] = Field(
        None, description="the API's database, e.g. `postgresql://user:pass@host/db` (psycopg 3); "
                          "unset: SQLite, `$FLYALONG_DATA/flyalong.db`")
    WEB: Annotated[Folder | None, Unset] = Field(
        None, description="the dashboard's folder; unset: `web/public` of the checkout (an "
                          "installed package has none beside it)")
    PLAYBACK_PORT: Port = Field(
        0, description="the port of the API's playback viewer (0: any free one)")

    # The live viewer (services/viewer/config.py; docs/viewer.md).
    VIEWER_HOST: Annotated[str, Unset] = Field(
        "127.0.0.1", description="the viewer's listen address (also the playback viewer's); "
                                 "`0.0.0.0` to be reached from other machines")
    VIEWER_PORT: Port = Field(
        8080, description="the viewer's web port; a port in use is an error (no silent move to the "
                          "next one, so the printed URL is right)")
    VIEWER_URL: Annotated[str | None, Unset] = Field(
        None, description="the live viewer's URL, as the API's `/system` gives it to the "
                          "dashboard; unset: `http://FLYALONG_VIEWER_HOST:FLYALONG_VIEWER_PORT`")

    # The live Foxglove server (`flyalong up --foxglove`, services/foxglove_live/config.py).
    FOXGLOVE_HOST: Annotated[str, Unset] = Field(
        "127.0.0.1", description="the live Foxglove server's listen address")
    FOXGLOVE_PORT: Port = Field(8765, description="its port (Foxglove's default)")

    # Recordings (services/recorder/catalog.py; docs/recording.md).
    RECORDINGS: Annotated[Folder, Unset] = Field(
        Path("recordings"), description="the recordings' folder, in the working directory unless "
                                        "absolute: the recorder writes there (created if "
                                        "missing), the API serves it, the viewer's Recordings "
                                        "folder looks there (and in `runs/`)")

    # The work one mission may ask for (services/planner/limits.py).
    MAX_STEPS: int = Field(
        20_000_000, description="control steps of one mission (duration × `control.rate_hz`; the "
                                "paper mission: 85 000): the planner and the API refuse more")
    MAX_STATES: int = Field(
        2_000_000, description="states one mission publishes (duration × `state_rate_hz`; the "
                               "paper mission: 8 500): the planner and the API refuse more")

    # The kinematics service (services/kinematics/service.py).
    KINEMATICS_SLOTS: int = Field(4, description="missions one kinematics service flies at once")
    KINEMATICS_QUEUE: int = Field(
        64, description="missions it keeps `queued` beyond those (more: `busy`)")

    # Robots (services/robot/_loader.py).
    MODELS: Folder | None = Field(
        None, description="the folder of the robot and target models (URDF, meshes); unset: "
                          "`models/` of the checkout")
    ROBOTS: Annotated[Folder | None, Unset] = Field(
        None, description="where uploaded robots go (the API's `POST /robots`), one folder for "
                          "every process of one `flyalong up`; unset: `$FLYALONG_DATA/robots`")

    # Each service's process (services/bus/runner.py, services/supervisor.py; the registry's
    # names). Text: a value that is no whole number is the runner's warning, not an error.
    NICE_PLANNER: str | None = _nice("planner", 0)
    NICE_KINEMATICS: str | None = _nice("kinematics", 0)
    NICE_MONITOR: str | None = _nice("monitor", 0)
    NICE_COLLISION: str | None = _nice("collision", 0)
    NICE_RECORDER: str | None = Field(
        None, description="added to the recorder process's nice value, a whole number (another "
                          "value: a warning, and 10); unset: 10, so on a busy machine the services "
                          "a mission's outcome waits for (kinematics, collision) get the CPU first "
                          "and the recorder catches up from its queue (`0`: as every other service)")
    NICE_VIEWER: str | None = _nice("viewer", 0)
    NICE_API: str | None = _nice("api", 0)
    NICE_FOXGLOVE: str | None = _nice("foxglove", 0)
    SUPERVISOR_PID: Annotated[int | None, Unset] = Field(
        None, description="set by `flyalong up` in each service it starts: the process the "
                          "service ends with (the kernel's parent-death signal)")

    # The compiled parts (services/native). Text: any value but `python` is the compiled core.
    CORE: str = Field(
        "native", description="`python`: the Python paths (the oracles) instead of the compiled "
                              "parts of services/native")

    # Sweeps (services/sweep/task.py; docs/sweeps.md).
    SWEEP_BUS_TIMEOUT: float = Field(
        2.0, description="seconds a sweep's Ray worker waits for the bus to open (no bus: its "
                         "runs are not published)")

    @classmethod
    def settings_customise_sources(cls, settings_cls: type[BaseSettings],
                                   init_settings: PydanticBaseSettingsSource,
                                   env_settings: PydanticBaseSettingsSource,
                                   dotenv_settings: PydanticBaseSettingsSource,
                                   file_secret_settings: PydanticBaseSettingsSource,
                                   ) -> tuple[PydanticBaseSettingsSource, ...]:
        # No .env file, no secrets folder: the environment is the one source.
        environ = _environ.get()
        return init_settings, _Environment(settings_cls, os.environ if environ is None else environ)

    @classmethod
    def from_env(cls, env: Mapping[str, str] | None = None) -> Settings:
        """The settings in `env`, else in this process's environment as it is now."""
        token = _environ.set(env)
        try:
            return cls()
        except ValidationError as err:
            raise SettingsError(_describe(err)) from None
        finally:
            _environ.reset(token)


# The mapping from_env reads, for the source it builds (a class method knows no arguments).
_environ: ContextVar[Mapping[str, str] | None] = ContextVar("flyalong_environ", default=None)


class _Environment(EnvSettingsSource):
    """pydantic-settings' reading of environment variables, from a given mapping."""

    def __init__(self, settings_cls: type[BaseSettings], environ: Mapping[str, str]) -> None:
        self.environ = environ
        super().__init__(settings_cls)

    def _load_env_vars(self) -> Mapping[str, str | None]:  # the hook its own sources override
        return {k: v for k, v in self.environ.items() if k.startswith(PREFIX)}


# Every field at its default, no environment read: the loaders' dataclasses default to these.
DEFAULTS = Settings.model_construct()


def one(name: str, env: Mapping[str, str] | None = None) -> Any:
    """One setting read and checked on its own: for import-time constants and hot paths (the
    compiled core's switch is asked once per block of the stream), where another variable's
    bad value is not this one's business and a whole reading (~2 ms) would cost. Cached by the
    variable's text, so a value set since is seen."""
    key = variable(name)
    return _one(name, (os.environ if env is None else env).get(key))


@lru_cache(maxsize=256)
def _one(name: str, raw: str | None) -> Any:
    if raw is None:
        return getattr(DEFAULTS, name)
    return getattr(Settings.from_env({PREFIX + name: raw}), name)


def variable(name: str) -> str:
    """The environment variable of a field, for writing a child's environment."""
    if name not in Settings.model_fields:
        raise KeyError(f"no setting {name}")
    return PREFIX + name


def _describe(err: ValidationError) -> str:
    seen: dict[str, str] = {}
    for e in err.errors():
        name = PREFIX + str(e["loc"][0])
        seen.setdefault(name, f"{name}: {_message(e)}")
    return "; ".join(seen.values())


def _message(e: ErrorDetails) -> str:
    ctx, got = e.get("ctx", {}), e["input"]
    if e["type"] == "value_error":
        return str(ctx["error"])
    if e["type"] in ("int_parsing", "int_from_float", "int_type"):
        return f"expected an integer, got {got!r}"
    if e["type"] in ("float_parsing", "float_type"):
        return f"expected a number, got {got!r}"
    if e["type"] == "greater_than_equal":
        return f"must be at least {ctx['ge']}, got {got}"
    if e["type"] == "literal_error":
        return f"expected {ctx['expected'].replace(chr(39), '')}, got {got!r}"
    return f"{e['msg']}, got {got!r}"


_KINDS: dict[Any, str] = {str: "text", int: "integer", float: "number", Path: "path",
                          SecretStr: "secret"}


def _kind(info: FieldInfo) -> str:
    if any(getattr(m, "func", None) is _port for m in info.metadata):
        return "port"
    kind = info.annotation
    if get_origin(kind) in (Union, UnionType):
        kind = next(a for a in get_args(kind) if a is not NoneType)
    if get_origin(kind) is Annotated:
        kind = get_args(kind)[0]
    if get_origin(kind) is Literal:
        return "one of " + ", ".join(f"`{a}`" for a in get_args(kind))
    return _KINDS[kind]


def _default(info: FieldInfo) -> str:
    return "(none)" if info.default is None else f"`{info.default}`"


def table(names: Iterable[str] | None = None) -> str:
    """The markdown table of the fields `names`, in that order (default: every field)."""
    fields = Settings.model_fields
    chosen = list(fields) if names is None else list(names)
    unknown = [n for n in chosen if n not in fields]
    if unknown:
        raise KeyError(f"no setting {', '.join(unknown)}")
    lines = ["| variable | type | default | what |", "|---|---|---|---|"]
    for name in chosen:
        info = fields[name]
        lines.append(f"| `{PREFIX}{name}` | {_kind(info)} | {_default(info)} | {info.description} |")
    return "\n".join(lines)


BLOCK = re.compile(r"^(?P<begin><!-- settings:begin(?P<names>(?: [A-Z0-9_]+)*) -->\n).*?"
                   r"^(?P<end><!-- settings:end -->)", re.DOTALL | re.MULTILINE)


def docs() -> list[Path]:
    """The pages that may hold settings blocks: the README and docs/."""
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def with_tables(text: str) -> str:
    """`text` (a doc) with each settings block's table replaced by the current one."""
    return BLOCK.sub(lambda m: m["begin"] + table(m["names"].split() or None) + "\n" + m["end"], text)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m services.settings", description=__doc__.split("\n")[0])
    p.add_argument("names", nargs="*", help="fields to list (default: every one)")
    p.add_argument("--markdown", action="store_true", help="print the markdown table (the default)")
    p.add_argument("--write", action="store_true", help="write the tables into the docs' blocks")
    args = p.parse_args(argv)
    if not args.write:
        print(table(args.names or None))
        return 0
    for doc in docs():
        text = doc.read_text(encoding="utf-8")
        if with_tables(text) != text:
            doc.write_text(with_tables(text), encoding="utf-8")
            print(doc.relative_to(ROOT))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
