"""A run's wall-clock limit (``termination.max_wall_s`` [s]): a run past it ends ``wall_time_exceeded``.

The clock runs on ``time.monotonic()`` from the start of :meth:`~rcmbench.sim.simulator.Simulation.run`
(nothing compiles at run time: the step is the C++ engine's). Two checks:

- between steps, always (:meth:`WallClock.exceeded`);
- inside a step, when the run is on its process's main thread (``rcmbench run``, a sweep's local
  workers, ``--workers 1``): a ``SIGALRM`` timer (``signal.setitimer``) set to the limit, whose
  handler raises :class:`WallTimeExceeded` in the main thread wherever Python code runs then, so a
  plug-in call in plain Python that sleeps or spins forever ends too. The timer repeats every
  :data:`REPEAT_S` while the run goes on, so a part that catches the exception is interrupted again.

Not bounded inside a step: compiled code that never returns (a C extension a plug-in calls, blocked
without returning to Python), and any run off the main thread (a Dask worker's
task thread, a run started from a user's thread) or while another ``ITIMER_REAL`` timer is running
(it is not taken over); those are checked between steps only.
"""

from __future__ import annotations

import math
import signal
import threading
import time

WALL_TIME_EXCEEDED = "wall_time_exceeded"  # a run's termination reason
REPEAT_S = 0.5  # after the limit, the alarm rings again this often [s] until the run has ended


class WallTimeExceeded(BaseException):
    """Raised by the alarm in the main thread. A BaseException, as KeyboardInterrupt is: a plug-in's
    ``except Exception`` (or the plug-in guard's) does not take it for the part's own error."""


class WallClock:
    """The limit of one run: :meth:`start`, :meth:`exceeded` between steps, :meth:`stop` at the end."""

    def __init__(self, limit_s: float | None):
        self.limit = limit_s  # [s]; None: no limit
        self.deadline = math.inf  # time.monotonic() past which the run has exceeded its limit [s]
        self.armed = False  # the alarm's handler raises only while this is set
        self.alarm = False  # the timer and handler are ours (to be restored by stop)
        self._previous = None

    def start(self) -> None:
        if self.limit is None:
            return
        self.deadline = time.monotonic() + self.limit
        if not hasattr(signal, "setitimer") or threading.current_thread() is not threading.main_thread():
            return
        if signal.getitimer(signal.ITIMER_REAL) != (0.0, 0.0):  # somebody else's timer: left alone
            return
        self._previous = signal.signal(signal.SIGALRM, self._ring)
        self.alarm = self.armed = True
        signal.setitimer(signal.ITIMER_REAL, self.limit, REPEAT_S)

    def _ring(self, signum, frame) -> None:
        """The alarm: raises once the limit has passed (it rings again while the run goes on)."""
        if self.armed and self.exceeded():
            raise WallTimeExceeded(self.detail("during"))

    def exceeded(self) -> bool:
        """Whether the run's time has passed the limit (the loop inlines this:
        ``time.monotonic() > clock.deadline``)."""
        return time.monotonic() > self.deadline

    def detail(self, when: str) -> str:
        """The run's termination detail (``when``: "during" a step, "after" one)."""
        return (f"the run's wall-clock time passed termination.max_wall_s = {self.limit:g} s "
                f"({'a call was interrupted' if when == 'during' else 'checked between steps'})")

    def stop(self) -> None:
        """Disarm and restore the previous SIGALRM handler. The caller sets ``armed = False`` first,
        in its own frame (an attribute store: Python runs no signal handler there), so an alarm that
        rings from then on raises nothing."""
        self.armed = False
        if self.alarm:
            self.alarm = False
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            signal.signal(signal.SIGALRM, signal.SIG_DFL if self._previous is None else self._previous)


__all__ = ["REPEAT_S", "WALL_TIME_EXCEEDED", "WallClock", "WallTimeExceeded"]
