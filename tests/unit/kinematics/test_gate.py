"""The kinematics' side of the collision check (services.kinematics.gate and .mailbox), pure:
bytes are fed in as the bus's subscriptions would deliver them."""

from __future__ import annotations

import threading
import time

from services.bus import Received
from services.kinematics.flight import Checked
from services.kinematics.gate import ClearanceGate, plain
from services.kinematics.mailbox import CANCEL_MEMORY, Mailboxes
from services.messages import (
    CancelRequest,
    Clearance,
    CollisionSummary,
    Keys,
    PairDistance,
    Pose,
    RobotState,
    decode,
    encode,
)

KEYS = Keys("t")


def state(seq: int) -> RobotState:
    p = Pose(position=[0, 0, 0])
    return RobotState(mission_id="m", seq=seq, t=seq / 100, base=p, base_twist=[0.0] * 6, q=[0.0],
                      dq=[0.0], ee=p, ee_ref=p, err_pos=0.0, err_rot=0.0, momentum=[0.0] * 6,
                      com=[0, 0, 0], sigma_min=1.0)


def clearance(seq: int, contact: bool = False) -> bytes:
    d = -0.001 if contact else 0.2
    pair = PairDistance(a="a", b="b", distance=d, point_a=[0, 0, 0], point_b=[0, 0, 0])
    return encode(Clearance(mission_id="m", seq=seq, t=seq / 100, min_distance=d, closest=pair,
                            in_collision=contact, below_margin=contact, closest_pairs=[pair]))


def deliver(mail: Mailboxes, topic: str, payload: bytes, mission: str = "m") -> None:
    key = KEYS.gate(mission, topic) if topic == "clearance" else KEYS.mission(mission, topic)
    mail.put(Received(key, payload))


def last(checked: Checked) -> Clearance | None:
    """What the one-state gate said: the contact, else the state's Clearance (None: none)."""
    return checked.contact or (decode(Clearance, checked.lines[-1]) if checked.lines else None)


def test_a_block_goes_to_the_check_as_one_message_and_waits_for_its_clearances():
    mail = Mailboxes(KEYS)
    sent: list[bytes] = []
    gate = ClearanceGate(mail.open_for("m"), lambda: True, first_wait=5.0, to_check=sent.append)
    block = [state(n) for n in range(3)]
    gate.send(block)
    assert sent == [b"\n".join(encode(s) for s in block)] and gate.sent == sent[0].split(b"\n")
    threading.Timer(0.1, deliver, (mail, "clearance", b"\n".join([clearance(0), clearance(1)]))).start()
    threading.Timer(0.2, deliver, (mail, "clearance", clearance(2))).start()
    got = gate.result(block)
    assert got.clearances == [] and got.contact is None  # plain ones: read, not decoded
    assert got.lines == [clearance(0), clearance(1), clearance(2)] and gate.acknowledged == 3
    # A contact ends the block's Clearances there: the check sends none after it.
    gate.send(block := [state(n) for n in range(3, 6)])
    deliver(mail, "clearance", b"\n".join([clearance(3), clearance(4, contact=True)]))
    got = gate.result(block)
    assert got.contact is not None and got.contact.seq == 4 and len(got.lines) == 2


def test_each_state_waits_for_its_clearance():
    mail = Mailboxes(KEYS)
    box = mail.open_for("m")
    gate = ClearanceGate(box, lambda: True, first_wait=5.0, step_wait=5.0)
    later = threading.Timer(0.2, deliver, (mail, "clearance", clearance(0)))
    later.start()
    started = time.monotonic()
    got = last(gate.result([state(0)]))
    assert got is not None and got.seq == 0 and time.monotonic() - started >= 0.15
    deliver(mail, "clearance", clearance(10, contact=True))
    assert last(gate.result([state(10)])).in_collision and gate.acknowledged == 2 and gate.active


def test_a_silent_collision_service_opens_the_gate_and_later_contacts_still_count():
    mail = Mailboxes(KEYS)
    box = mail.open_for("m")
    logged: list[str] = []
    gate = ClearanceGate(box, lambda: True, logged.append, first_wait=0.1, step_wait=0.1)
    assert last(gate.result([state(0)])) is None and not gate.active and "no Clearance" in logged[0]
    assert last(gate.result([state(1)])) is None  # open: no wait at all
    deliver(mail, "clearance", clearance(1, contact=True))  # late, but a contact is a contact
    assert last(gate.result([state(2)])).in_collision


def test_no_collision_service_or_an_early_verdict_means_no_wait():
    mail = Mailboxes(KEYS)
    gate = ClearanceGate(mail.open_for("m"), lambda: False, first_wait=30.0)
    assert not gate.active and last(gate.result([state(0)])) is None
    box = mail.open_for("m")
    gate = ClearanceGate(box, lambda: True, first_wait=30.0)
    deliver(mail, "verdict", encode(CollisionSummary(verdict="unchecked", safety_clearance=0.05,
                                                     detail="no pairs")))
    started = time.monotonic()
    assert last(gate.result([state(0)])) is None and not gate.active and time.monotonic() - started < 1.0
    assert box.verdict is not None and box.verdict.detail == "no pairs"


def test_a_cancel_wakes_a_waiting_gate_and_is_kept_for_a_mission_not_flying_yet():
    mail = Mailboxes(KEYS)
    box = mail.open_for("m")
    gate = ClearanceGate(box, lambda: True, first_wait=30.0)
    request = CancelRequest(mission_id="m", requested_by="test", wall_time=0.0)
    threading.Timer(0.2, deliver, (mail, "cancel", encode(request))).start()
    started = time.monotonic()
    assert last(gate.result([state(0)])) is None and time.monotonic() - started < 5.0
    assert box.cancel == request and gate.active  # woken, not given up on the check
    # Before its plan: remembered, and handed to its mailbox when it opens.
    now = [0.0]
    mail = Mailboxes(KEYS, clock=lambda: now[0])
    deliver(mail, "cancel", encode(request.model_copy(update={"mission_id": "n"})), mission="n")
    assert mail.pending_cancel("n") is not None
    assert mail.open_for("n").cancel is not None and mail.pending_cancel("n") is None
    deliver(mail, "cancel", encode(request.model_copy(update={"mission_id": "o"})), mission="o")
    now[0] = CANCEL_MEMORY + 1
    assert mail.pending_cancel("o") is None  # a stale cancel does not stop a later run


def test_bad_payloads_and_other_missions_are_ignored():
    mail = Mailboxes(KEYS)
    box = mail.open_for("m")
    deliver(mail, "cancel", b"{not json")
    deliver(mail, "verdict", b"[]")
    deliver(mail, "clearance", clearance(0), mission="other")
    deliver(mail, "cancel", encode(CancelRequest(mission_id="other", wall_time=0.0)))  # wrong key
    mail.put(object())
    assert box.cancel is None and box.verdict is None and box.clearances.empty()


def test_a_collision_service_gone_while_waited_for_opens_the_gate_at_once():
    """The step wait bounds a service that is there and silent; one whose token goes (killed)
    opens the gate within a slice, not at the end of the wait."""
    mail = Mailboxes(KEYS)
    box = mail.open_for("m")
    alive = [True]
    logged: list[str] = []
    gate = ClearanceGate(box, lambda: alive[0], logged.append, first_wait=30.0, step_wait=30.0)
    threading.Timer(0.2, lambda: alive.__setitem__(0, False)).start()
    started = time.monotonic()
    assert last(gate.result([state(0)])) is None and not gate.active
    assert 0.15 < time.monotonic() - started < 1.0
    assert logged == ["flying on without waiting for the collision check: the collision service is gone"]


def test_only_plain_clearances_are_read_without_decoding():
    """A Clearance in contact or within the margin is always decoded (it changes the flight),
    whatever its place in the block; so is anything not in the serializer's compact form. A
    plain one's seq is read from its bytes: a line missing from a block is waited for, never
    counted as another state's."""
    assert plain(clearance(7)) == 7 and plain(clearance(0, contact=True)) is None
    margin = encode(decode(Clearance, clearance(1)).model_copy(update={"below_margin": True}))
    spaced = clearance(0).replace(b'"in_collision":false', b'"in_collision": false')
    twice = clearance(0)[:-1] + b',"in_collision":true}'
    odd_seq = clearance(0).replace(b'"seq":0', b'"seq":-1')
    assert not any(plain(x) is not None for x in (margin, spaced, twice, odd_seq, b"", b"{}"))
    mail = Mailboxes(KEYS)
    gate = ClearanceGate(mail.open_for("m"), lambda: True, first_wait=5.0, step_wait=0.3)
    block = [state(n) for n in range(4)]
    deliver(mail, "clearance", b"\n".join([clearance(0), margin, b"not json", clearance(2)]))
    started = time.monotonic()
    got = gate.result(block)  # the block's last (seq 3) never came: waited for, then the gate opens
    assert time.monotonic() - started >= 0.25 and not gate.active
    assert [c.seq for c in got.clearances] == [1] and got.clearances[0].below_margin
    assert got.lines == [clearance(0), margin, clearance(2)] and gate.acknowledged == 3
