"""What every sans-I/O transaction shares: timeouts, the retry budget, progress and the result.

A machine never reads a clock. The driver (``MavLink.run``) waits ``timeout_s`` for a message
of one of the machine's ``accepts`` types, calls ``on_message`` (or ``on_timeout`` when the wait
ran out), sends what comes back, and re-arms its wait whenever ``progress`` changes, so that
traffic the machine ignores (other components, other tours) cannot postpone a timeout forever.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar, Generic, TypeVar

from ferry_gcs.errors import LinkError, LinkTimeout
from ferry_gcs.mavlink.messages import Message, Target, addressed_to, from_target

__all__ = ["GCS", "Machine", "Timeouts"]

R = TypeVar("R")
E = TypeVar("E", bound=LinkError)

GCS = Target(system=255, component=190)
"""The ground station's own ids (wire contract)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Timeouts:
    """Retry timing of a transaction (defaults: the mission spec's, QGC's and MAVSDK's;
    docs/PROTOCOL.md §4)."""

    ack_s: float = 1.5
    """Wait for the first answer and for a final ACK before re-sending [s]."""
    item_s: float = 0.25
    """Wait for each item while the GCS drives a transfer (download) [s]."""
    max_retries: int = 5
    """Re-sends of one message before ``LinkTimeout``; any progress resets the count."""

    def __post_init__(self) -> None:
        if self.ack_s <= 0 or self.item_s <= 0:
            raise ValueError(f"timeouts must be > 0 s, got ack_s={self.ack_s} item_s={self.item_s}")
        if self.max_retries < 0:
            raise ValueError(f"max_retries must be >= 0, got {self.max_retries}")


class Machine(ABC, Generic[R]):
    """Base of the transactions: ``start``, ``on_message``, ``on_timeout``, ``done``, ``result``.

    A subclass implements ``start`` and ``on_message`` and moves the transaction on only through
    ``_send`` (arm a wait), ``_advance`` (progress within one wait) and ``_finish`` (the result);
    errors it raises come from ``_error`` so they name the transaction (``LinkError.step``).
    """

    accepts: ClassVar[frozenset[type[Message]]] = frozenset()
    """Message types the driver should hand to ``on_message``."""
    warn_on_timeout: ClassVar[bool] = True
    """The driver logs every re-send at WARNING; a machine for which silence is an expected
    answer (node discovery on a vehicle without FERRY_NODE_INFO) logs them at DEBUG."""

    def __init__(
        self, *, target: Target, gcs: Target = GCS, timeouts: Timeouts | None = None, what: str
    ) -> None:
        self.target = target
        self.gcs = gcs
        self.timeouts = timeouts or Timeouts()
        self.what = what
        self._wait_s = self.timeouts.ack_s
        self._retries = 0
        self._progress = 0
        self._pending: list[Message] = []
        self._done = False
        self._outcome: tuple[R] | None = None
        """(result,) once finished (a 1-tuple, so a result of None is still a result)."""

    @abstractmethod
    def start(self) -> list[Message]:
        """The first message(s) to send (may finish at once: nothing to do)."""

    @abstractmethod
    def on_message(self, msg: Message) -> list[Message]:
        """React to one message of an ``accepts`` type; return what to send."""

    @property
    def done(self) -> bool:
        """True once the transaction finished successfully."""
        return self._done

    @property
    def result(self) -> R:
        """The transaction's outcome; only valid when ``done``."""
        if self._outcome is None:
            raise RuntimeError(f"{self.what}: not done")
        return self._outcome[0]

    @property
    def timeout_s(self) -> float:
        """How long the driver should wait for the next message [s]."""
        return self._wait_s

    @property
    def progress(self) -> int:
        """Bumped whenever a relevant message moved the transaction on (re-arms the wait)."""
        return self._progress

    @property
    def resend(self) -> list[Message]:
        """What a timeout re-sends (the last message(s) waiting for an answer)."""
        return list(self._pending)

    @property
    def retries(self) -> int:
        """Re-sends since the last progress."""
        return self._retries

    def relevant(self, msg: Message) -> bool:
        """From our peer and for us: everything else is ignored (other systems/components/GCSs)."""
        return from_target(msg, self.target) and addressed_to(msg, self.gcs)

    def on_timeout(self) -> list[Message]:
        """Re-send the pending message(s), or raise ``LinkTimeout`` once the retries are spent."""
        if self._done:
            return []
        self._retries += 1
        if self._retries > self.timeouts.max_retries:
            raise self._error(
                LinkTimeout,
                f"{self._waiting_for()}: no answer from "
                f"{self.target.system}/{self.target.component} after "
                f"{self.timeouts.max_retries} retries of {self._wait_s:g} s",
            )
        return self.resend

    def _error(self, kind: type[E], detail: str) -> E:
        """``kind("WHAT: detail", step=WHAT)``: an error of this transaction, to raise."""
        return kind(f"{self.what}: {detail}", step=self.what)

    def _advance(self, resend: Sequence[Message] | None = None) -> None:
        """Progress within the current wait (re-arms it, resets the retries); ``resend``
        replaces what a timeout re-sends."""
        self._progress += 1
        self._retries = 0
        if resend is not None:
            self._pending = list(resend)

    def _count_retry(self) -> int:
        """One more silent wait; returns the retries since the last progress."""
        self._retries += 1
        return self._retries

    def _resend_instead(self, out: Sequence[Message]) -> None:
        """What the next timeout re-sends, without counting progress."""
        self._pending = list(out)

    def _send(self, out: Sequence[Message], *, wait_s: float) -> list[Message]:
        """Arm the wait for an answer to ``out``; ``out`` is what a timeout re-sends."""
        self._progress += 1
        self._retries = 0
        self._wait_s = wait_s
        self._pending = list(out)
        return list(out)

    def _finish(self, result: R, out: Sequence[Message] = ()) -> list[Message]:
        self._progress += 1
        self._done = True
        self._outcome = (result,)
        self._pending = []
        return list(out)

    def _waiting_for(self) -> str:
        names = ", ".join(m.NAME for m in self._pending) or "nothing"
        return f"waiting after {names}"
