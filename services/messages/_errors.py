"""Why a mission cannot be done, as an exception that knows its failure reason."""

from __future__ import annotations


class MissionError(ValueError):
    """A mission that cannot be done. `reason` is a MissionEvent failure reason, `detail` the
    words a person reads (it names the field, the joint, the body...)."""

    reason = "invalid"

    def __init__(self, detail: str, reason: str | None = None) -> None:
        super().__init__(detail)
        self.detail = detail
        if reason is not None:
            self.reason = reason


def failure_of(err: BaseException) -> tuple[str, str]:
    """The (reason, detail) a mission fails with because of `err`: the one mapping from
    errors to failure reasons. Anything that is not a MissionError is a bug: `internal`."""
    if isinstance(err, MissionError):
        return err.reason, err.detail
    return "internal", repr(err)
