"""A robot uploaded on one host flies on another: host A runs the API, the planner and the
monitor with the upload in its data folder; host B runs kinematics, collision and recorder with
a data folder of its own that has never seen the model. B's services take it by (name,
digest) from the plan, fetch it over the bus from A, check and cache it."""

from __future__ import annotations

import base64
from pathlib import Path

import httpx
import pytest

from services.messages import load_mission
from services.recorder.reading import read_all
from services.robot import MODELS_DIR, urdf_digest
from tests.support.missions import short_paper
from tests.support.paths import PAPER
from tests.support.sse_client import collect
from tests.support.system import Running, System, scratch

pytestmark = pytest.mark.system

CHASER = MODELS_DIR / "chaser"


def upload_body(name: str) -> dict:
    return {"name": name, "urdf": (CHASER / "chaser.urdf").read_text(),
            "srdf": (CHASER / "chaser.srdf").read_text(),
            "files": {f"meshes/{p.name}": base64.b64encode(p.read_bytes()).decode()
                      for p in (CHASER / "meshes").iterdir()}}


def test_an_uploaded_robot_flies_on_the_services_of_another_host():
    host_a = System(prefix="two-hosts", only=("api", "planner", "monitor"))
    host_a.start(timeout=120)
    data_b = Path(scratch("flyalong-host-b-", host_a))
    env_b = {**host_a.env, "FLYALONG_DATA": str(data_b),
             "FLYALONG_RECORDINGS": str(data_b / "recordings")}
    env_b.pop("FLYALONG_ROBOTS", None)
    host_b = [Running(System.cli("service", name), env_b) for name in
              ("kinematics", "collision", "recorder")]
    try:
        for p in host_b:
            p.out.wait_for("running as", 60)
        with httpx.Client(base_url=host_a.api_url, timeout=60) as http:
            r = http.post("/robots", json=upload_body("far-twin"))
            assert r.status_code == 201, r.text
            uploaded = Path(host_a.env["FLYALONG_DATA"]) / "robots" / "far-twin" / "far-twin.urdf"
            digest = urdf_digest(uploaded)
            assert not (data_b / "robots" / "far-twin").exists()  # host B never had it
            doc = short_paper(load_mission(PAPER)).model_dump(mode="json", exclude_none=True)
            del doc["id"]
            doc.update(robot="far-twin", realtime_factor="Infinity", state_rate_hz=10.0)
            mid = http.post("/missions", json=doc).json()["id"]
            code, _ = collect(http, f"/missions/{mid}/events", timeout=120)
            assert code == 200
            end = http.get(f"/missions/{mid}").json()
            assert (end["status"], end["verdict"]) == ("completed", "safe"), end
        # B fetched it once, into its cache by digest, byte for byte A's model.
        cached = data_b / "model-cache" / digest / "far-twin.urdf"
        assert cached.is_file() and urdf_digest(cached) == digest
        # B's recorder attached the robot it flew.
        recording = next((data_b / "recordings").rglob(f"{mid}*.mcap"))
        _, info = read_all(recording)
        assert info.footer
        attached = {a.name: a.data for a in info.attachments}
        assert attached["far-twin.urdf"] == uploaded.read_bytes()
        text = "\n".join(p.out.text() for p in host_b)
        assert "fetching far-twin" in text, text[-3000:]
    finally:
        for p in host_b:
            p.stop()
        host_a.stop()
