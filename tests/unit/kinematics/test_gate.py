"""The kinematics' side of the collision check (services.kinematics.gate, .mailbox, .activity,
.checker_wait), pure: bytes are fed in as the bus's subscriptions would deliver them; the
back-pressure waits run on a clock of their own (minutes of waiting in no time)."""

from __future__ import annotations

import threading
import time

from services.bus import Received
from services.kinematics.activity import Activities
from services.kinematics.checker_wait import CHECKED, WAIT, CheckerWait
from services.kinematics.flight import Checked
from services.kinematics.gate import ClearanceGate, plain
from services.kinematics.mailbox import CANCEL_MEMORY, Mailbox, Mailboxes
from services.messages import (
    CancelRequest,
    CheckProgress,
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
    gate = ClearanceGate(mail.open_for("m"), lambda: True, to_check=sent.append)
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
    gate = ClearanceGate(box, lambda: True)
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
    gate = ClearanceGate(box, lambda: True, logged.append, stuck_wait=0.1)
    assert last(gate.result([state(0)])) is None and not gate.active and "no Clearance" in logged[0]
    assert last(gate.result([state(1)])) is None  # open: no wait at all
    deliver(mail, "clearance", clearance(1, contact=True))  # late, but a contact is a contact
    assert last(gate.result([state(2)])).in_collision


def test_no_collision_service_or_an_early_verdict_means_no_wait():
    mail = Mailboxes(KEYS)
    gate = ClearanceGate(mail.open_for("m"), lambda: False, stuck_wait=30.0)
    assert not gate.active and last(gate.result([state(0)])) is None
    box = mail.open_for("m")
    gate = ClearanceGate(box, lambda: True, stuck_wait=30.0)
    deliver(mail, "verdict", encode(CollisionSummary(verdict="unchecked", safety_clearance=0.05,
                                                     detail="no pairs")))
    started = time.monotonic()
    assert last(gate.result([state(0)])) is None and not gate.active and time.monotonic() - started < 1.0
    assert box.verdict is not None and box.verdict.detail == "no pairs"


def test_a_cancel_wakes_a_waiting_gate_and_is_kept_for_a_mission_not_flying_yet():
    mail = Mailboxes(KEYS)
    box = mail.open_for("m")
    gate = ClearanceGate(box, lambda: True, stuck_wait=30.0)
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
    gate = ClearanceGate(box, lambda: alive[0], logged.append, stuck_wait=30.0)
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
    gate = ClearanceGate(mail.open_for("m"), lambda: True, stuck_wait=0.3)
    block = [state(n) for n in range(4)]
    deliver(mail, "clearance", b"\n".join([clearance(0), margin, b"not json", clearance(2)]))
    started = time.monotonic()
    got = gate.result(block)  # the block's last (seq 3) never came: waited for, then the gate opens
    assert time.monotonic() - started >= 0.25 and not gate.active
    assert [c.seq for c in got.clearances] == [1] and got.clearances[0].below_margin
    assert got.lines == [clearance(0), margin, clearance(2)] and gate.acknowledged == 3


# ---- back-pressure: the gate waits as long as the check progresses (on a clock of its own)

class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


class ScriptedBox(Mailbox):
    """A mailbox on a fake clock: a wait with nothing queued moves the clock on by its timeout
    at once, and what the script holds for that time arrives (as the bus would deliver it)."""

    def __init__(self, clock: Clock, script: list[tuple[float, bytes | CheckProgress]]) -> None:
        super().__init__("m")
        self.clock, self.script = clock, sorted(script, key=lambda s: s[0])

    def next_clearance(self, timeout: float):
        if self.clearances.empty():
            self.clock.t += timeout
            while self.script and self.script[0][0] <= self.clock.t:
                self.clearances.put(self.script.pop(0)[1])
        return super().next_clearance(0.0)


def progress(backlog: int = 40) -> CheckProgress:
    return CheckProgress(mission_id="m", service="collision/c-1", checked=0, backlog=backlog)


def scripted(script, alive=lambda: True, stuck_wait: float = 30.0):
    clock = Clock()
    box = ScriptedBox(clock, script)
    told: list[tuple[str, str, float | None]] = []
    logged: list[str] = []
    gate = ClearanceGate(box, alive, logged.append, stuck_wait=stuck_wait, clock=clock,
                         activity=Activities(lambda *a: told.append(a), clock=clock))
    return gate, clock, told, logged


def test_a_check_that_is_behind_is_waited_for_as_long_as_it_says_so():
    """Two minutes of a collision service far behind (it says so every second), then the
    Clearances: the gate waited for them all that time, never opened, and told the wait (once
    it had lasted a second) and the flight going on (once the gap since was over)."""
    words = [(float(t), progress()) for t in range(1, 120)]
    gate, clock, told, logged = scripted([*words, (120.0, clearance(0))])
    told_at: list[float] = []
    tell = gate.activity.tell
    gate.activity.tell = lambda *a: (told_at.append(clock.t), tell(*a))
    gate.send([state(0)])
    got = gate.result([state(0)])
    assert got.lines == [clearance(0)] and gate.active and gate.opened is None and not logged
    assert 120.0 <= clock.t < 120.2
    assert [a for a, _, _ in told] == ["waiting-for-check", "flying"]
    assert "40 messages behind" in told[0][1] and told[0][2] == 0.0
    assert 2.0 <= told_at[0] < 2.2 and told_at[1] == clock.t  # the first GAP after the start
    clock.t += 5.0
    gate.box.clearances.put(clearance(1))  # there before it is looked for: no wait, nothing told
    gate.result([state(1)])
    assert len(told) == 2


def test_a_checker_stalled_for_seconds_is_waited_out():
    """SIGSTOP for 10 s: no Clearance, no word; then it goes on. Within the stuck bound: the
    states are checked, none unchecked."""
    gate, clock, told, logged = scripted([(10.0, clearance(0)), (10.0, clearance(1))])
    gate.send(block := [state(0), state(1)])
    assert gate.result(block).lines == [clearance(0), clearance(1)] and gate.active
    assert gate.acknowledged == 2 and not logged and 10.0 <= clock.t < 10.2


def test_a_stuck_checker_opens_the_gate_after_the_bound_and_says_why():
    """Alive (its token) but silent for the stuck bound: the gate opens, with the reason, and the
    bound counts from the last word (words for 20 s, then nothing: open at ~50 s)."""
    gate, clock, told, logged = scripted([(float(t), progress()) for t in range(1, 21)])
    gate.send([state(0)])
    got = gate.result([state(0)])
    assert got.lines == [] and not gate.active and 50.0 <= clock.t < 50.2
    assert gate.opened is not None and "stuck" in gate.opened and "for 30 s" in gate.opened
    assert logged == [f"flying on without waiting for the collision check: {gate.opened}"]
    assert [a for a, _, _ in told] == ["waiting-for-check", "flying"]
    clock.t += 3.0
    then = clock.t
    assert gate.result([state(1)]).lines == [] and clock.t == then  # open: no wait at all


def test_a_word_of_progress_is_no_clearance():
    """A CheckProgress ends a wait's slice but counts as no state checked."""
    gate, clock, told, logged = scripted([(0.5, progress()), (2.0, clearance(0))])
    gate.send([state(0)])
    got = gate.result([state(0)])
    assert got.lines == [clearance(0)] and gate.acknowledged == 1
    assert gate.progress == progress()
    assert told == []  # waited 2 s, but the change is due only GAP after the start of the flight


def test_the_verdict_is_waited_for_while_the_checker_progresses():
    done = CollisionSummary(verdict="safe", safety_clearance=0.05, states_checked=1)
    gate, clock, told, _ = scripted([(float(t), progress()) for t in range(1, 60)])
    box = gate.box
    box.script.append((60.0, b"late"))  # any word keeps it waiting

    def publish_verdict():
        box.verdict = done

    # The verdict comes at 70 s (a reply into the mailbox, like the one published).
    orig = box.next_clearance

    def next_clearance(timeout):
        got = orig(timeout)
        if clock.t >= 70.0 and box.verdict is None:
            publish_verdict()
        return got

    box.next_clearance = next_clearance  # type: ignore[method-assign]
    assert gate.verdict() == done and 70.0 <= clock.t < 70.2
    assert told[0][0] == "waiting-for-verdict"
    # No word at all: a reason after the stuck bound; a collision service gone: at once.
    gate, clock, _, _ = scripted([])
    assert "no word for 30 s" in gate.verdict() and 30.0 <= clock.t < 30.2
    alive = [True]
    gate, clock, _, _ = scripted([], alive=lambda: alive[0])
    alive[0] = False
    assert gate.verdict() == "the collision service is gone" and clock.t == 0.0


def test_progress_reaches_its_mission_only():
    mail = Mailboxes(KEYS)
    box = mail.open_for("m")
    mail.put(Received(KEYS.gate("m", "progress"), encode(progress())))
    mail.put(Received(KEYS.gate("m", "progress"), b"{}"))  # not a CheckProgress
    mail.put(Received(KEYS.gate("m", "progress"), encode(progress().model_copy(update={"mission_id": "n"}))))
    mail.put(Received(KEYS.gate("other", "progress"), encode(progress())))
    assert box.next_clearance(0.0) == progress() and box.next_clearance(0.0) is None


# ---- what a mission does now, told cheaply

def test_an_activity_is_told_on_change_only_once_it_has_lasted_and_not_too_often():
    clock = Clock()
    told: list[str] = []
    a = Activities(lambda activity, _d, _t: told.append(activity), clock=clock,
                   shown_after=1.0, gap=2.0)
    clock.t = 5.0
    a.now("waiting-for-check")
    clock.t = 5.9
    a.now("flying")  # a wait of 0.9 s: part of flying, never told
    a.now("waiting-for-check")
    clock.t = 6.8
    a.tick()
    assert told == []
    clock.t = 7.0
    a.tick()
    assert told == ["waiting-for-check"]  # it has lasted a second
    clock.t = 7.5
    a.now("flying")
    a.now("waiting-for-check")
    clock.t = 8.0
    a.now("flying")
    assert told == ["waiting-for-check"]  # within the gap: held back
    clock.t = 9.0
    a.tick()
    assert told == ["waiting-for-check", "flying"]  # the latest, once the gap is over
    a.now("flying")
    assert told == ["waiting-for-check", "flying"]  # no change, nothing told


# ---- no collision service: wait for one, or say that there is none

def test_a_mission_waits_for_a_collision_service_that_was_there_and_flies_checked_once_back():
    w = CheckerWait(started=0.0, grace=2.0, patience=60.0)
    assert w.turn("a", alive=False, now=0.5) == WAIT  # just started: the tokens are on their way
    assert w.turn("a", alive=True, now=1.0) == CHECKED and w.seen
    assert w.turn("b", alive=False, now=10.0) == WAIT  # it went: b waits for it
    assert w.turn("b", alive=False, now=69.9) == WAIT
    assert w.turn("b", alive=True, now=69.95) == CHECKED  # back in time: b flies checked
    assert w.turn("c", alive=False, now=100.0) == WAIT
    late = w.turn("c", alive=False, now=160.0)
    assert late.fly and late.unchecked == "no collision service came back within 60 s"
    assert w.turn("c", alive=False, now=161.0) == late  # until it starts (forget)
    w.forget("c")
    assert w.waiting == {}


def test_a_deployment_without_a_collision_service_flies_at_once_and_says_so():
    w = CheckerWait(started=0.0, grace=2.0, patience=60.0)
    assert w.turn("a", alive=False, now=1.0) == WAIT
    go = w.turn("a", alive=False, now=2.0)
    assert go.fly and go.unchecked == "no collision service is running" and w.waiting == {}
