"""The assignment of missions to instances (services.bus.assign), in-process: rendezvous
hashing, claims, settle and back-off, orphans for a retry."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from services.bus.assign import SETTLE, WARMUP, Assigner, Decision, owner, ranked

chunk = st.text("abcdefghijklmnopqrstuvwxyz0123456789-", min_size=1, max_size=12)
instances = st.sets(chunk, min_size=1, max_size=8)


@settings(deadline=None)
@given(chunk, instances, st.sets(chunk, max_size=4))
def test_exactly_one_owner_and_it_is_alive(mission: str, live: set[str], claims: set[str]) -> None:
    who = owner(mission, live, claims)
    assert who in live
    # Everyone with the same view agrees, whatever the order they list it in.
    assert owner(mission, sorted(live, reverse=True), sorted(claims)) == who
    # A live claimant wins over every instance that did not claim.
    if live & claims:
        assert who in claims


def test_no_owner_without_a_live_instance() -> None:
    assert owner("m", [], ["a"]) is None


@settings(max_examples=30, deadline=None)  # a loaded machine: timing is not the point
@given(st.integers(min_value=2, max_value=6), st.integers(min_value=0, max_value=10_000))
def test_an_unrelated_instance_moves_about_one_in_n(n: int, salt: int) -> None:
    missions = [f"m-{salt}-{i}" for i in range(600)]
    live = {f"host-{salt}-{i}" for i in range(n)}
    before = {m: owner(m, live) for m in missions}
    joined = live | {"newcomer"}
    after = {m: owner(m, joined) for m in missions}
    moved = [m for m in missions if after[m] != before[m]]
    # Only the newcomer's winnings move, and they all go to it: ~1/(n+1) of the missions.
    assert all(after[m] == "newcomer" for m in moved)
    assert abs(len(moved) / len(missions) - 1 / (n + 1)) < 0.1
    # And when it leaves again, each mission goes back where it was.
    assert {m: owner(m, live) for m in missions} == before
    # An instance leaving moves only its own missions.
    gone = sorted(live)[0]
    rest = live - {gone}
    assert all(owner(m, rest) == before[m] for m in missions if before[m] != gone)


def test_the_load_is_spread() -> None:
    live = [f"k-{i}" for i in range(3)]
    counts = {i: 0 for i in live}
    for m in range(3000):
        counts[owner(f"mission-{m}", live)] += 1  # type: ignore[index]
    assert all(900 < c < 1100 for c in counts.values()), counts


def _warm(me: str, live: set[str]) -> Assigner:
    a = Assigner(me, now=0.0)
    for i in live:
        a.join(i, 0.0)
    return a


def test_alone_it_goes_at_once_after_warmup() -> None:
    a = Assigner("a", now=0.0)
    assert a.decide("m", 0.01) is Decision.WAIT  # just started: the others may be on their way
    t = WARMUP + 0.01
    assert a.decide("m", t) is Decision.CLAIM
    assert a.decide("m", t) is Decision.GO  # no settle time when alone
    assert a.decide("m", t + 5) is Decision.GO


def test_with_others_the_owner_settles_then_goes() -> None:
    live = {"a", "b", "c"}
    m = "mission-1"
    boss = ranked(m, live)[0]
    views = {i: _warm(i, live) for i in live}
    t = WARMUP + 1
    assert [views[i].decide(m, t) for i in sorted(live)].count(Decision.CLAIM) == 1
    assert views[boss].decide(m, t + SETTLE / 2) is Decision.WAIT
    assert views[boss].decide(m, t + SETTLE) is Decision.GO
    for i in live - {boss}:
        views[i].claimed(m, boss, now=t)
        assert views[i].decide(m, t + SETTLE) is Decision.THEIRS


@settings(deadline=None)
@given(chunk, st.sets(chunk, min_size=2, max_size=6), st.data())
def test_disagreeing_views_resolve_to_one(mission: str, live: set[str], data) -> None:
    """Each instance sees an arbitrary part of the membership (it has not heard of the others
    yet); those that believe they own the mission claim; once the claims have crossed (within
    the settle time) exactly one goes."""
    t = WARMUP + 1
    views = {}
    for i in live:
        seen = data.draw(st.sets(st.sampled_from(sorted(live))), label=f"{i} sees")
        views[i] = _warm(i, seen | {i})
    claimers = [i for i, v in views.items() if v.decide(mission, t) is Decision.CLAIM]
    assert claimers  # somebody always believes it is theirs (the best-ranked of its own view)
    for v in views.values():
        for c in claimers:
            v.claimed(mission, c, now=t)
    goes = [i for i, v in views.items() if v.decide(mission, t + SETTLE) is Decision.GO]
    assert goes == [ranked(mission, claimers)[0]]


def test_a_lower_claim_heard_late_does_not_stop_a_settled_owner() -> None:
    a = _warm("a", {"a", "b"})
    m = next(f"m{i}" for i in range(100) if ranked(f"m{i}", {"a", "b"})[0] == "a")
    t = WARMUP + 1
    assert a.decide(m, t) is Decision.CLAIM
    assert a.decide(m, t + SETTLE) is Decision.GO
    a.claimed(m, "b", now=t + 1)
    assert a.decide(m, t + 1) is Decision.GO


def test_a_higher_claim_within_the_settle_time_makes_it_back_off() -> None:
    # "a" has not heard of "b" yet and claims; "b" ranks higher and claims too.
    m = next(f"m{i}" for i in range(100) if ranked(f"m{i}", {"a", "b", "c"})[:2] == ["b", "a"])
    a = _warm("a", {"a"})
    a.join("c", 0.0)  # not alone: it settles
    t = WARMUP + 1
    assert a.decide(m, t) is Decision.CLAIM
    a.claimed(m, "b", now=t + 0.01)  # the claim brings "b" into the view
    assert "b" in a.live
    assert a.decide(m, t + 0.02) is Decision.BACK_OFF
    assert a.decide(m, t + SETTLE) is Decision.THEIRS


def test_a_dead_claimant_leaves_an_orphan_with_its_attempt() -> None:
    a = _warm("a", {"a", "b"})
    a.claimed("m", "b", attempt=1, attempts=2, now=1.0)
    a.claimed("n", "b", attempt=1, attempts=1, now=1.0)
    a.claimed("n", "a", attempt=1, attempts=1, now=1.0)  # "a" holds n too: not orphaned
    orphans = a.leave("b", 2.0)
    assert [(o.mission_id, o.attempt, o.attempts) for o in orphans] == [("m", 1, 2)]
    assert a.attempt("m") == 2  # a retry
    assert a.attempt("n") == 1  # competing with a live claim: the same attempt
    # The dead claimant's late claim does not bring it back.
    a.claimed("m", "b", attempt=1, attempts=2, now=2.1)
    assert "b" not in a.live
    assert a.decide("m", 3.0) is Decision.CLAIM  # the only one left
    a.forget("m")
    assert a.attempt("m") == 1


def test_another_s_mission_is_looked_at_again_when_its_owner_leaves():
    a = _warm("a", {"a", "b"})
    m = next(f"m{i}" for i in range(100) if ranked(f"m{i}", {"a", "b"})[0] == "b")
    t = WARMUP + 1
    assert a.decide(m, t) is Decision.THEIRS
    assert a.decide(m, t) is Decision.THEIRS  # kept: the same view
    a.leave("b", t)
    assert a.decide(m, t) is Decision.CLAIM


# --- giving a mission up, and withdrawing from the share (a recorder that cannot write) ----

@settings(deadline=None)
@given(chunk, instances, st.sets(chunk, max_size=4), st.sets(chunk, max_size=3), st.sets(chunk, max_size=3))
def test_the_owner_never_released_it_and_a_withdrawn_one_only_keeps_its_claim(
        mission: str, live: set[str], claims: set[str], out: set[str], released: set[str]) -> None:
    who = owner(mission, live, claims, out, released)
    candidates = live - released
    if not candidates:
        assert who is None
        return
    if candidates & claims:  # a standing claim wins, withdrawn or not
        assert who in candidates & claims
    elif candidates - out:
        assert who in candidates - out
    else:
        assert who is None  # only withdrawn instances, none of which claimed: nobody takes it
    # Everyone with the same view agrees.
    assert owner(mission, sorted(live), sorted(claims), sorted(out), sorted(released)) == who


def _owned_by(first: str, live: set[str]) -> str:
    return next(f"m{i}" for i in range(200) if ranked(f"m{i}", live)[0] == first)


def test_a_released_mission_goes_to_the_next_in_its_ranking_at_once() -> None:
    live = {"a", "b", "c"}
    m = _owned_by("a", live)
    nxt = ranked(m, live)[1]
    views = {i: _warm(i, live) for i in live}
    t = WARMUP + 1
    assert views["a"].decide(m, t) is Decision.CLAIM
    for v in views.values():
        v.claimed(m, "a", now=t)
    assert views["a"].decide(m, t + SETTLE) is Decision.GO
    assert views[nxt].decide(m, t + SETTLE) is Decision.THEIRS  # remembered as a's ...
    for v in views.values():  # a cannot write it: its `released` event, heard by everyone
        v.gave_up(m, "a")
    assert views["a"].decide(m, t + 1) is Decision.THEIRS and not views["a"].holds(m)
    assert views[nxt].decide(m, t + 1) is Decision.CLAIM  # ... until a gave it up
    for v in views.values():
        v.claimed(m, nxt, now=t + 1)
    assert views[nxt].decide(m, t + 1 + SETTLE) is Decision.GO
    third = (live - {"a", nxt}).pop()
    assert views[third].decide(m, t + 2) is Decision.THEIRS
    # A claim of a made late (it had not heard its own release yet) does not bring it back.
    views[nxt].claimed(m, "a", now=t + 2)
    assert views[nxt].decide(m, t + 2) is Decision.GO
    assert views[nxt].others(m) == {third}


def test_a_withdrawn_instance_takes_no_new_mission_but_keeps_what_it_holds() -> None:
    live = {"a", "b"}
    held = _owned_by("a", live)
    new = next(f"n{i}" for i in range(200) if ranked(f"n{i}", live)[0] == "a")
    a, b = _warm("a", live), _warm("b", live)
    t = WARMUP + 1
    assert a.decide(held, t) is Decision.CLAIM
    b.claimed(held, "a", now=t)
    assert a.decide(held, t + SETTLE) is Decision.GO
    a.withdraw("a", t + 1)  # its directory became unwritable; b hears its withdrawal token
    b.withdraw("a", t + 1)
    assert a.decide(held, t + 1) is Decision.GO  # its claim stands until it releases it
    assert b.decide(held, t + 1) is Decision.THEIRS
    assert a.decide(new, t + 1) is Decision.THEIRS  # a new mission goes to b, whole
    assert b.decide(new, t + 1) is Decision.CLAIM
    assert a.others(new) == {"b"} and b.others(new) == set()
    # Back in once it can write again: its missions from then on are its own once more.
    a.rejoin("a", t + 2)
    b.rejoin("a", t + 2)
    later = next(f"l{i}" for i in range(200) if ranked(f"l{i}", live)[0] == "a")
    assert a.decide(later, t + 2) is Decision.CLAIM
    assert b.decide(later, t + 2) is Decision.THEIRS


def test_a_withdrawn_instance_alone_takes_nothing() -> None:
    a = Assigner("a", now=0.0)
    a.withdraw("a", 0.0)
    t = WARMUP + 1
    assert not a.alone(t)
    assert a.decide("m", t) is Decision.THEIRS
    assert a.others("m") == set()
    a.rejoin("a", t)
    assert a.decide("m", t) is Decision.CLAIM
    # Its view has just changed (the others may not have heard it is back): it settles.
    assert a.decide("m", t + SETTLE / 2) is Decision.WAIT
    assert a.decide("m", t + SETTLE) is Decision.GO
