"""How long a test may wait, from this machine's clock now: never a fixed window.

The machine is shared and often busy (2 cores, load 15-25 seen). A wait that is a fixed
(sub-)second window fails there although nothing is wrong. Every wait in the tests that ends in
a failure is instead scaled from a yardstick measured on the same machine just before, doing
similar work: a busy machine stretches the yardstick and the awaited work alike. A wait that
passes returns as soon as its answer arrives, so a generous margin costs nothing when all is well.
"""

from __future__ import annotations

MARGIN = 10.0
"""How many times its yardstick a wait may take."""


def patience_s(measured_s: float, *, times: float = 1.0, plus_s: float = 0.0) -> float:
    """``plus_s`` + MARGIN x ``times`` x ``measured_s`` [s].

    ``measured_s``: the yardstick, timed here just now (a run's time per trial, a plain download,
    a process's start-up); ``times``: how many yardsticks the awaited work holds; ``plus_s``: what
    does not scale with the machine (the product's own timeouts, which run by the wall clock).
    """
    if not measured_s >= 0.0:
        raise ValueError(f"patience_s: a yardstick is a measured time >= 0 s, not {measured_s}")
    return plus_s + MARGIN * times * measured_s


STARTS_S: list[float] = []
"""Every peer process start-up the tests timed in this session [s] (``start_sitl`` of
``tests/sitl/conftest.py``: from the spawn to its readiness line)."""


def answer_wait_s(window_s: float) -> float:
    """How long to wait for an answer the protocol expects within ``window_s`` [s]: the window
    plus the patience for the slowest start-up in STARTS_S (an interpreter with numpy and
    pymavlink starting: a busy machine stretches it and every answer alike)."""
    return patience_s(max(STARTS_S, default=0.0), plus_s=window_s)
