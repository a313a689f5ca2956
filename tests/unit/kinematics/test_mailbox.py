"""The flights' mailboxes when the kinematics is cut off from the bus (Mailboxes.lose): every
flight then stops, woken at once from the gate's wait, and a mission opened later is not."""

from __future__ import annotations

import threading
import time

from services.kinematics.gate import ClearanceGate
from services.kinematics.mailbox import Mailboxes
from services.messages import Keys, Pose, RobotState


def state(seq: int) -> RobotState:
    p = Pose(position=[0, 0, 0])
    return RobotState(mission_id="m", seq=seq, t=seq / 100, base=p, base_twist=[0.0] * 6, q=[0.0],
                      dq=[0.0], ee=p, ee_ref=p, err_pos=0.0, err_rot=0.0, momentum=[0.0] * 6,
                      com=[0, 0, 0], sigma_min=1.0)


def test_a_cut_stops_every_flight_and_wakes_a_gate_that_waits():
    mail = Mailboxes(Keys("t"))
    boxes = {m: mail.open_for(m) for m in ("m", "n")}
    gate = ClearanceGate(boxes["m"], lambda: True, stuck_wait=30.0)
    lost: list[str] = []
    threading.Timer(0.2, lambda: lost.extend(mail.lose("cut off"))).start()
    started = time.monotonic()
    checked = gate.result([state(0)])
    assert not checked.lines and time.monotonic() - started < 5.0  # not the 30 s
    assert sorted(lost) == ["m", "n"]
    assert all(b.lost == "cut off" and b.wake.is_set() for b in boxes.values())
    mail.close("m")
    assert mail.open_for("m").lost is None  # a flight started after the cut flies
