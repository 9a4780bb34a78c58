"""A run's wall-clock limit (``termination.max_wall_s`` [s]): a run past it ends ``wall_time_exceeded``.

The clock runs on ``time.monotonic()`` from the start of :meth:`~rcmbench.sim.simulator.Simulation.run`
(nothing compiles at run time: the step is the C++ engine's). Three checks:

- between steps, always (the engine's loop; :meth:`WallClock.exceeded`);
- inside a step, when the run is on its process's main thread (``rcmbench run``, a sweep's local
  workers, ``--workers 1``): a ``SIGALRM`` timer (``signal.setitimer``) set to the limit, whose
  handler raises :class:`WallTimeExceeded` in the main thread wherever Python code runs then, so a
  plug-in call in plain Python that sleeps or spins forever ends too;
- inside a step, anywhere else (a Dask worker's task thread, a run from a user's thread, a main thread
  whose ``ITIMER_REAL`` timer is somebody else's): a watchdog thread raises :class:`WallTimeExceeded`
  in the run's thread (``rcmbench._engine.raise_in_thread``: CPython's ``PyThreadState_SetAsyncExc``),
  where it fires the next time that thread runs Python code, so a plug-in spinning in Python ends; one
  blocked in a C call (``time.sleep``, a socket) ends when the call returns.

Both raise again every :data:`REPEAT_S` while the run goes on, so a part that catches the exception is
interrupted again. Not bounded inside a step: compiled code that never returns (a C extension a
plug-in calls, blocked without returning to Python; on a thread, any blocking C call until it
returns): those are checked between steps only, and ended from outside the process where there is
one to end: ``rcmbench run`` exits (:func:`process_deadline`), a sweep's pool kills the run's worker
(:data:`KILL_GRACE_S` past the limit, both). The playground's live session has no limit.
"""

from __future__ import annotations

import contextlib
import math
import signal
import threading
import time

WALL_TIME_EXCEEDED = "wall_time_exceeded"  # a run's termination reason
REPEAT_S = 0.5  # after the limit, the alarm rings again this often [s] until the run has ended
KILL_GRACE_S = 30.0  # a process (or pool worker) whose run has not returned this long past its limit ends [s]


class WallTimeExceeded(BaseException):
    """Raised by the alarm in the main thread, or by the watchdog in the run's thread (without a
    message: the run's termination says why). A BaseException, as KeyboardInterrupt is: a plug-in's
    ``except Exception`` (or the plug-in guard's) does not take it for the part's own error."""


class WallClock:
    """The limit of one run: :meth:`start`, :meth:`exceeded` between steps, :meth:`stop` at the end."""

    def __init__(self, limit_s: float | None):
        self.limit = limit_s  # [s]; None: no limit
        self.deadline = math.inf  # time.monotonic() past which the run has exceeded its limit [s]
        self.armed = False  # the alarm's handler and the watchdog raise only while this is set
        self.alarm = False  # the timer and handler are ours (to be restored by stop)
        self._previous = None
        self._watchdog = None  # the watchdog thread (a run off the main thread), and what it shares:
        self._lock = threading.Lock()  # held while it raises, and while stop() disarms
        self._done = threading.Event()  # set by stop()
        self._thread = 0  # the run's thread (threading.get_ident())

    def start(self) -> None:
        if self.limit is None:
            return
        self.deadline = time.monotonic() + self.limit
        main = hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread()
        if main and signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0):  # else somebody else's timer: left alone
            self._previous = signal.signal(signal.SIGALRM, self._ring)
            self.alarm = self.armed = True
            signal.setitimer(signal.ITIMER_REAL, self.limit, REPEAT_S)
            return
        from rcmbench import _engine

        self._raise_in_thread = _engine.raise_in_thread  # looked up now: stop() then imports nothing
        self._thread = threading.get_ident()
        self.armed = True
        self._watchdog = threading.Thread(target=self._watch, name="rcmbench-wall-clock", daemon=True)
        self._watchdog.start()

    def _watch(self) -> None:
        """The watchdog: at the limit, and every REPEAT_S after it while the run is armed, raises
        WallTimeExceeded in the run's thread. Between reading ``armed`` and raising it calls no Python
        code, so the run's thread (which clears ``armed`` with a plain store, where it runs nothing
        either) cannot disarm in between: once ``armed`` is False, nothing more is raised."""
        wait = self.limit
        while not self._done.wait(max(wait, 0.0)):
            late = time.monotonic() > self.deadline
            with self._lock:
                if not self.armed:
                    return
                if late:
                    self._raise_in_thread(self._thread, WallTimeExceeded)
            wait = REPEAT_S if late else self.deadline - time.monotonic()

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
        """Disarm, restore the previous SIGALRM handler, end the watchdog. The caller sets ``armed =
        False`` first, in its own frame (an attribute store: Python runs no signal handler and no
        pending exception there), so an alarm or the watchdog raises nothing from then on; an
        exception raised before it that has not fired yet fires at the next call, this one, so the
        caller calls stop() again, in its own frame, until it returns (a helper function would take
        the exception at its own entry, before its ``try``). A pending exception is let fire, never
        cleared: clearing one with ``PyThreadState_SetAsyncExc(id, NULL)`` signals the interpreter's
        eval breaker, which on CPython 3.11 only the thread that holds an exception resets, so with
        none held it stays set for good (every thread then takes the slow path at each check, and a
        profiled one loops at a function's entry: measured, ``cProfile`` hung)."""
        self.armed = False
        if self.alarm:
            self.alarm = False
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            signal.signal(signal.SIGALRM, signal.SIG_DFL if self._previous is None else self._previous)
        if self._watchdog is not None:
            with self._lock:  # the watchdog, if it is checking now, finishes its check first
                self.armed = False
            self._done.set()
            self._watchdog = None


def overdue(limit_s: float) -> str:
    """Why a run is ended from outside its process (``rcmbench run`` exits, the pool kills its worker)."""
    return (f"had not returned {KILL_GRACE_S:g} s past termination.max_wall_s = {limit_s:g} s (a call its clock "
            "could not interrupt, such as compiled code that never returns)")


@contextlib.contextmanager
def process_deadline(limit_s: float | None, what: str):
    """For a process that runs one run (``rcmbench run``): should the run not have returned
    :data:`KILL_GRACE_S` past ``limit_s`` [s] (its own clock could not end a call, such as compiled
    code that never returns), the process says so on stderr and exits with code 1. A native thread
    (``rcmbench._engine.exit_after``), since code that never returns may hold the GIL; nothing is
    written then (the run's folder is written at its end, atomically)."""
    if limit_s is None:
        yield
        return
    from rcmbench import _engine

    timer = _engine.exit_after(limit_s + KILL_GRACE_S, f"error: {what} {overdue(limit_s)}: exiting, nothing written\n")
    try:
        yield
    finally:
        timer.cancel()


__all__ = ["KILL_GRACE_S", "REPEAT_S", "WALL_TIME_EXCEEDED", "WallClock", "WallTimeExceeded", "overdue",
           "process_deadline"]
