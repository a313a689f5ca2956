"""The API's resource envelopes: what wraps the messages of services.messages (which are
served as they are, never copied) into REST resources with their links."""

from __future__ import annotations

import datetime as dt
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from services.messages import (
    Activity,
    CollisionSummary,
    MissionEvent,
    MissionSpec,
    MissionSummary,
    SweepReport,
    SweepRun,
    SweepSpec,
    SweepStatus,
)

from .lifecycle import Status

Verdict = Literal["safe", "clearance-violated", "collision", "unchecked"]


class Envelope(BaseModel):
    # The messages inside carry inf (a real-time factor) as "Infinity": so does the envelope.
    model_config = ConfigDict(ser_json_inf_nan="strings")


class MissionLinks(Envelope):
    self: str
    events: str
    cancel: str
    recording: str
    states_csv: str
    summary: str
    plots: dict[str, str]  # name -> its PNG (`coverage`: a mission with a coverage only)
    coverage_csv: str | None = None  # a mission with a coverage: its samples, one a row


class KeyNumbers(Envelope):
    """What a list of missions shows of each, from its summary and collision verdict (None
    until known): the paper's numbers and the check's closest approach."""

    planned_duration: float  # s simulated, from the spec (an approach without a duration: its bound)
    duration: float | None = None  # s simulated, reached
    wall_time: float | None = None  # s the flight took
    min_clearance: float | None = None  # m, closest monitored pair over the mission
    safety_clearance: float | None = None  # m, the margin it was checked against
    circle_base_rotation_deg: float | None = None  # the base's turn over the first closed circle
    circle_return_error: float | None = None  # m, the probe's return error over that circle
    base_rotation_deg: float | None = None  # over the whole mission
    base_translation: float | None = None  # m, over the whole mission
    max_err_pos: float | None = None  # m, tracking
    max_err_rot_deg: float | None = None
    max_com_drift: float | None = None  # m


class Handover(Envelope):
    """A recorder that gave the mission up (it could not write it) for the next to take over."""

    recorder: str  # "recorder/<instance>" that released it
    at: dt.datetime
    detail: str  # why, and how far it had recorded ("after 812 messages, states to t=3.420 s")


class Recording(Envelope):
    """Where the mission's recording is: `pending` (no recorder has taken it yet), `recording`,
    `handing-over` (a recorder that could not write released it; the next takes it over),
    `recorded` (its files are closed), `not-recorded` (a recorder could not write it and no
    other took it over: the mission flew on to its own outcome; `reason` says why). A mission
    taken over lists its handovers; its recording then begins at the last one."""

    state: Literal["pending", "recording", "handing-over", "recorded", "not-recorded"]
    recorder: str | None = None  # the recorder that last claimed it, or that recorded it
    reason: str | None = None  # not-recorded: the recorder's word
    handovers: list[Handover] = []


class EventRecord(Envelope):
    seq: int  # 1, 2, ... per mission: the SSE id
    received: dt.datetime  # when the API stored it
    event: MissionEvent


class Mission(Envelope):
    """A mission: what was asked (spec), where it is (status), how it ended (reason, verdict,
    summary), what happened (events, numbered) and where its files are (links)."""

    id: str
    status: Status
    reason: str | None = None  # why it failed or was cancelled
    detail: str = ""
    verdict: Verdict | None = None  # the collision verdict, once known
    robot: str
    description: str = ""
    # POSTed here, published on the bus by another client, or a run of a sweep (/sweeps)
    origin: Literal["api", "bus", "sweep"]
    created: dt.datetime
    updated: dt.datetime
    started: dt.datetime | None = None
    ended: dt.datetime | None = None
    cancel_requested: dt.datetime | None = None
    sim_time: float | None = None  # s simulated, as of the last event
    # What it is doing now, as the kinematics last told (None before it took the mission and
    # once it ended): queued, waiting-for-checker, flying, waiting-for-check, waiting-for-verdict
    activity: Activity | None = None
    spec: MissionSpec
    events: list[EventRecord]
    summary: MissionSummary | None = None
    collision: CollisionSummary | None = None
    artifacts: dict[str, int]  # name -> bytes, of the files known so far
    recording: Recording
    numbers: KeyNumbers
    links: MissionLinks


class MissionBrief(Envelope):
    """A mission in a listing."""

    id: str
    status: Status
    reason: str | None = None
    verdict: Verdict | None = None
    robot: str
    description: str = ""
    created: dt.datetime
    updated: dt.datetime
    sim_time: float | None = None
    activity: Activity | None = None  # what it is doing now (Mission.activity)
    numbers: KeyNumbers
    links: MissionLinks


class MissionPage(Envelope):
    items: list[MissionBrief]
    next_cursor: str | None = None  # pass as ?cursor= for the next (older) page
    next: str | None = None  # the next page's URL


class JointInfo(BaseModel):
    name: str
    lower: float  # rad
    upper: float  # rad
    velocity: float  # rad/s


class RobotInfo(BaseModel):
    name: str  # the model folder (MissionSpec.robot)
    model: str  # the URDF's robot name
    dof: int
    mass: float  # kg
    joints: list[JointInfo]
    frames: list[str]
    collision_bodies: int
    urdf: str  # URL of the URDF


class RobotUpload(BaseModel):
    """A robot to register (POST /robots): its URDF and the mesh files the URDF names."""

    model_config = ConfigDict(extra="forbid")
    name: str = Field(max_length=64, description="the model's name on the bus (MissionSpec.robot): "
                      "lower-case letters, digits, '-', '_'", examples=["my-arm"])
    urdf: str = Field(max_length=4_000_000, description="the URDF's XML text; meshes named by "
                      "paths relative to it, each among `files`; a frame `probe` is the probe")
    srdf: str | None = Field(default=None, max_length=1_000_000, description="the SRDF: the body "
                             "pairs the collision check leaves out (adjacent links)")
    files: dict[str, str] = Field(default_factory=dict, description="mesh files by their path "
                                  "relative to the URDF (`meshes/link1.stl`) → contents in base64")


class SegmentKindInfo(BaseModel):
    """A segment kind of MissionSpec.trajectory, as a form is built from it."""

    name: str  # the segment's `type`
    description: str
    spec_schema: dict = Field(description="the segment's JSON schema (its $defs inline)")
    hints: dict[str, dict[str, str]] = Field(description="field -> label, unit, placeholder, "
                                             "hint, widget")
    new: dict = Field(description="a new segment of this kind, as the dashboard adds it")


class PresetInfo(BaseModel):
    name: str
    id: str
    description: str
    robot: str
    duration: float  # s simulated
    spec: str  # URL of the MissionSpec


class ServiceHealth(BaseModel):
    instances: list[str]


class Health(BaseModel):
    status: Literal["ok", "degraded"]  # degraded: a service a mission needs has no instance
    api: str  # this instance
    database: str  # backend
    bus_prefix: str
    services: dict[str, ServiceHealth]
    missing: list[str]


class BusInfo(BaseModel):
    mode: str  # peer / client / router
    connect: list[str]  # Zenoh endpoints
    listen: list[str]
    prefix: str


class SystemInfo(BaseModel):
    """Where this API runs and what it runs with (the dashboard's System page)."""

    api: str  # this instance
    host: str
    url: str  # where it listens
    versions: dict[str, str]  # python and the packages, as installed here
    bus: BusInfo
    database: str  # its URL, without the password
    recordings: str  # the recorder's folder, as this API finds it
    viewer: str | None  # the live 3D viewer (FLYALONG_VIEWER_URL, else its host and port)
    limits: dict[str, int]
    token: bool  # a token is needed


class SweepLinks(Envelope):
    self: str
    rerun_failed: str
    report_png: str
    report_json: str


class SweepBrief(Envelope):
    """A sweep in a listing."""

    id: str
    status: SweepStatus
    description: str = ""
    base_mission: str = ""  # the id its base mission spec has (the runs are <sweep id>-<index>)
    created: dt.datetime
    updated: dt.datetime
    runs: int
    progress: dict[str, int]  # run status -> runs
    pass_rate: float | None = None  # once its report is written
    links: SweepLinks


class Sweep(SweepBrief):
    """A sweep: its file (spec), the base mission after its overrides, every run with its
    concrete spec, seed and outcome (its mission: /missions/{mission_id}), and the report."""

    seed: int
    spec: SweepSpec
    base: MissionSpec
    out_dir: str  # its recordings and report, on the API's host
    items: list[SweepRun]  # the runs, by index (summaries: at /missions/{mission_id})
    report: SweepReport | None = None
    # The report's thresholds in words, one line each, as report.png writes them
    # (services.sweep.report.describe_threshold).
    threshold_lines: list[str] = []


class SweepPage(Envelope):
    items: list[SweepBrief]
    next_cursor: str | None = None
    next: str | None = None
