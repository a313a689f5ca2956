"""Which instance of a service handles a mission: pure (no bus, no clock of its own).

Rendezvous (highest-random-weight) hashing of the mission id over the live instances, as seen
through liveliness, confirmed by a claim (a `claimed` MissionEvent) and a settle time:

- every instance ranks the live instances for a mission by hash(mission id, instance): the
  highest is the owner. Everyone computes the same answer from the same membership, and an
  instance joining or leaving moves only the missions it wins or held (~1/n of them);
- the owner publishes a claim and waits SETTLE seconds before it acts (publishes anything
  that others would see twice). A live claimant beats any instance that did not claim, and
  among live claimants the highest-ranked wins: two instances that briefly disagree about
  membership both claim, see each other's claim within the settle time, and the lower-ranked
  one backs off before it has published anything;
- a claim that has settled is committed: it is not given up for a claim heard later (only an
  instance that had not yet heard of it can make one, within the message delay);
- an instance that has just started does not claim for WARMUP seconds (the liveliness of the
  others is still reaching it); alone for that long, it acts at once (no settle delay);
- an instance may give a mission up (`released`: a recorder that cannot write it): it is out of
  that mission's ranking from then on, on every instance, and the next one takes it over; and
  it may withdraw from the share (it cannot do its part at all): it then claims no new mission
  and is ranked for none, though its claims still stand until it releases them.

The service wires this to the bus: it reports membership (`join`/`leave`) and the claims it
hears (`claimed`), asks `decide` for each mission it receives a message of, and publishes a
claim when told to. See docs/architecture.md ("Several instances per service").
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from collections.abc import Iterable
from dataclasses import dataclass
from enum import Enum

SETTLE = 0.25  # s a claim waits for competing claims (claims travel in ~ms; margin for load)
WARMUP = 0.5  # s a new instance hears liveliness before it claims anything
MEMORY = 8192  # missions whose claims are remembered (the oldest are forgotten first)


def score(mission_id: str, instance: str) -> int:
    """The instance's weight for this mission: the same on every host and every run."""
    digest = hashlib.blake2b(f"{mission_id}\x00{instance}".encode(), digest_size=8).digest()
    return int.from_bytes(digest, "big")


def ranked(mission_id: str, instances: Iterable[str]) -> list[str]:
    """Instances from the mission's owner down; ties (a 64-bit collision) broken by name."""
    return sorted(set(instances), key=lambda i: (score(mission_id, i), i), reverse=True)


def owner(mission_id: str, live: Iterable[str], claims: Iterable[str] = (),
          out: Iterable[str] = (), released: Iterable[str] = ()) -> str | None:
    """Who handles the mission: the highest-ranked live instance that claimed it, or with no
    live claimant the highest-ranked live instance not `out` of the share (withdrawn); never
    one that `released` it. None when no instance can."""
    live = set(live).difference(released)
    claimants = live.intersection(claims)
    order = ranked(mission_id, claimants or live.difference(out))
    return order[0] if order else None


class Decision(Enum):
    CLAIM = "claim"  # mine: publish a claim now (then ask again)
    WAIT = "wait"  # ask again later (settling, or warming up)
    GO = "go"  # mine, settled: act
    BACK_OFF = "back-off"  # I claimed, but a higher-ranked live instance claimed too
    THEIRS = "theirs"  # another instance's


@dataclass
class Claim:
    instance: str
    attempt: int
    attempts: int  # at most (1 + the spec's retries)


@dataclass
class Orphan:
    """A mission whose every claimant died before it ended."""

    mission_id: str
    attempt: int  # the highest attempt claimed
    attempts: int


class Assigner:
    """One instance's view: the live instances of its service, the claims it heard, and its
    own claims (when each was made, which are committed)."""

    def __init__(self, me: str, now: float, settle: float = SETTLE, warmup: float = WARMUP) -> None:
        self.me = me
        self.settle, self.warmup = settle, warmup
        self.started = now
        self.changed = now  # last membership change
        self.live: set[str] = {me}
        self.gone: set[str] = set()  # seen leaving: a late claim of theirs does not revive them
        self.claims: OrderedDict[str, dict[str, Claim]] = OrderedDict()
        self.mine: dict[str, float] = {}  # mission -> when I claimed it (not yet committed)
        self.committed: OrderedDict[str, None] = OrderedDict()
        self.out: set[str] = set()  # withdrawn from the share: ranked for no new mission
        self.released: OrderedDict[str, set[str]] = OrderedDict()  # mission -> who gave it up
        # Missions found another's, at which view (`version` moves with every membership change
        # and claim): their next messages are sorted out without hashing again.
        self.version = 0
        self.theirs: OrderedDict[str, int] = OrderedDict()

    # --- what the bus says -------------------------------------------------------------

    def join(self, instance: str, now: float) -> None:
        if instance not in self.live:
            self.live.add(instance)
            self.gone.discard(instance)
            self.changed = now
            self.version += 1

    def leave(self, instance: str, now: float) -> list[Orphan]:
        """An instance is gone; returns the missions it was the last live claimant of (not
        ended: the caller forgets ended missions with `forget`)."""
        if instance == self.me or instance not in self.live:
            return []
        self.live.discard(instance)
        self.gone.add(instance)
        self.changed = now
        self.version += 1
        out = []
        for mid, claims in self.claims.items():
            if instance in claims and not self.live.intersection(claims):
                top = max(claims.values(), key=lambda c: c.attempt)
                out.append(Orphan(mid, top.attempt, top.attempts))
        return out

    def claimed(self, mission_id: str, instance: str, attempt: int = 1, attempts: int = 1,
                now: float | None = None) -> None:
        """A claim heard (our own too). A claim of an instance not yet seen alive means it is
        (its claim can travel faster than its token); one seen leaving stays gone."""
        if instance not in self.gone and instance not in self.live and now is not None:
            self.join(instance, now)
        self.version += 1
        claims = self.claims.setdefault(mission_id, {})
        self.claims.move_to_end(mission_id)
        known = claims.get(instance)
        if known is None or attempt >= known.attempt:
            claims[instance] = Claim(instance, attempt, attempts)
        while len(self.claims) > MEMORY:
            self.claims.popitem(last=False)

    def withdraw(self, instance: str, now: float) -> None:
        """The instance takes no new mission (it cannot do its part); its claims still stand."""
        if instance not in self.out:
            self.out.add(instance)
            self.changed = now
            self.version += 1

    def rejoin(self, instance: str, now: float) -> None:
        """The instance takes missions again."""
        if instance in self.out:
            self.out.discard(instance)
            self.changed = now
            self.version += 1

    def gave_up(self, mission_id: str, instance: str) -> None:
        """The instance released the mission: out of its ranking for good (the next one takes
        it over); this instance's own release drops its hold on it."""
        self.version += 1
        self.released.setdefault(mission_id, set()).add(instance)
        self.released.move_to_end(mission_id)
        while len(self.released) > MEMORY:
            self.released.popitem(last=False)
        self.claims.get(mission_id, {}).pop(instance, None)
        if instance == self.me:
            self.release(mission_id)

    def others(self, mission_id: str) -> set[str]:
        """The live instances besides this one that could take the mission over."""
        return self.live - self.out - self.released.get(mission_id, set()) - {self.me}

    def forget(self, mission_id: str) -> None:
        """The mission ended: nothing more to decide about it."""
        self.claims.pop(mission_id, None)
        self.released.pop(mission_id, None)
        self.mine.pop(mission_id, None)
        self.committed.pop(mission_id, None)
        self.theirs.pop(mission_id, None)

    # --- what to do ----------------------------------------------------------------------

    def alone(self, now: float) -> bool:
        return self.live == {self.me} and not self.out and now - self.changed >= self.warmup

    def claimants(self, mission_id: str) -> set[str]:
        return set(self.claims.get(mission_id, {}))

    def attempt(self, mission_id: str) -> int:
        """The attempt a new claim of this mission makes: that of a live competing claim, or
        one more than any dead claimant's (a retry), or the first."""
        claims = self.claims.get(mission_id, {})
        live = [c.attempt for c in claims.values() if c.instance in self.live]
        if live:
            return max(live)
        return 1 + max((c.attempt for c in claims.values()), default=0)

    def owner(self, mission_id: str) -> str | None:
        return owner(mission_id, self.live, self.claimants(mission_id), self.out,
                     self.released.get(mission_id, ()))

    def decide(self, mission_id: str, now: float) -> Decision:
        if mission_id in self.committed:
            return Decision.GO
        claimed_at = self.mine.get(mission_id)
        if claimed_at is not None:
            if self.owner(mission_id) != self.me:
                del self.mine[mission_id]
                return Decision.BACK_OFF
            if now - claimed_at >= (0.0 if self.alone(now) else self.settle):
                del self.mine[mission_id]
                self.committed[mission_id] = None
                while len(self.committed) > MEMORY:
                    self.committed.popitem(last=False)
                return Decision.GO
            return Decision.WAIT
        if self.theirs.get(mission_id) == self.version:
            return Decision.THEIRS
        if self.owner(mission_id) != self.me:
            self.theirs[mission_id] = self.version
            self.theirs.move_to_end(mission_id)
            while len(self.theirs) > MEMORY:
                self.theirs.popitem(last=False)
            return Decision.THEIRS
        if now - self.started < self.warmup:
            return Decision.WAIT  # the others' liveliness may not have reached us yet
        self.mine[mission_id] = now
        return Decision.CLAIM

    def holds(self, mission_id: str) -> bool:
        """Committed to this mission (it acts on it)."""
        return mission_id in self.committed

    def release(self, mission_id: str) -> None:
        """Done with it here (a retry elsewhere may claim it again)."""
        self.committed.pop(mission_id, None)
        self.mine.pop(mission_id, None)
