"""The playground's method switch: the running (RCM variant, controller, feature set) has one owner.

The owner is the live run's scenario (:class:`rcmbench.sim.live.LiveRun`); the GUI only shows it.
A request names one element (``rcm``, ``controller`` or ``features``) and is made on the latest pair
wanted: the one queued, else the one being prepared, else the one running. One worker thread
prepares one pair at a time outside the run's lock (:meth:`LiveRun.prepare`: it validates the pair
and builds its engine step on a throw-away simulation, well under a second, while the run goes on), then makes it run under the lock (:meth:`LiveRun.change`, a few ms). A
request made while a pair is being prepared is queued, a later one replaces it (the last one wins),
and it is prepared once the pending one runs or fails. A pair that fails (refused, invalid,
failed to build) is reported and the run goes on with the pair it had. After every transition
``on_change`` gets the new :class:`SwitchState`; the GUI re-syncs from the running pair then.
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable
from dataclasses import dataclass

from rcmbench.config import ConfigError, ScenarioConfig
from rcmbench.variants import all_variants

TUNED = ("r_max", "eta")  # the VFI options the playground's sliders set: not part of a variant's name


def variant_of(rcm: dict) -> str:
    """The label of :func:`rcmbench.variants.all_variants` whose options match ``rcm`` (the options
    in :data:`TUNED` aside when no label matches them too), else the model's name."""
    variants = all_variants()
    for ignore in ((), TUNED):
        for label, v in variants.items():
            if all(rcm.get(k) == val for k, val in v.items() if k not in ignore):
                return label
    return str(rcm.get("model"))


@dataclass(frozen=True)
class Pair:
    """What the method dropdowns show: an RCM variant label, a controller and a feature set name."""

    rcm: str
    controller: str
    features: str

    @classmethod
    def of(cls, scenario: ScenarioConfig) -> "Pair":
        return cls(variant_of(scenario.rcm.model_dump(mode="json")), scenario.controller.name, scenario.features.set)

    def __str__(self) -> str:
        return f"{self.rcm} / {self.controller} / {self.features}"


@dataclass(frozen=True)
class SwitchState:
    """The switch after a transition: ``last`` is ``requested``, ``queued``, ``preparing``,
    ``running`` (the pair prepared runs now), ``failed`` or ``unchanged``; ``message`` says it."""

    running: Pair
    preparing: Pair | None
    queued: Pair | None
    last: str
    message: str
    error: bool = False


class PairSwitcher:
    """Switches ``live`` (a :class:`LiveRun` guarded by ``lock``) to the pairs requested, one at a time.

    ``changes_of(pair)`` gives the partial scenario that makes ``pair`` run (called by the worker,
    when the pair's preparation starts); ``on_change(state)`` is called after every transition,
    from the requesting thread or the worker, with no lock held: it must not block.
    """

    def __init__(self, live, lock, changes_of: Callable[[Pair], dict], on_change: Callable[[SwitchState], None]):
        self.live, self.lock, self.changes_of, self.on_change = live, lock, changes_of, on_change
        self._cv = threading.Condition()
        self._wanted: Pair | None = None  # queued: prepared after the pending one
        self._preparing: Pair | None = None
        self._busy = False  # the worker has a pair and has not yet published what became of it
        self._closed = False
        self.state = SwitchState(self.running(), None, None, "unchanged", "")
        self.thread = threading.Thread(target=self._work, name="rcmbench-switch", daemon=True)
        self.thread.start()

    def running(self) -> Pair:
        """The pair that runs: read from the run's scenario, the only record of it."""
        return Pair.of(self.live.scenario)

    @property
    def idle(self) -> bool:
        """Nothing queued or being prepared, and the last transition published."""
        with self._cv:
            return self._settled()

    def _settled(self) -> bool:
        return not self._busy and self._wanted is None

    def request(self, **element: str) -> SwitchState:
        """Ask for the latest pair wanted with ``element`` changed (``rcm=``, ``controller=`` or
        ``features=``); returns at once, with the state it leaves."""
        with self._cv:
            running = self.running()
            pair = dataclasses.replace(self._wanted or self._preparing or running, **element)
            if self._preparing is None and pair == running:
                self._wanted = None
                state = self._set("unchanged", f"{pair} is running")
            elif pair == self._preparing:
                self._wanted = None
                state = self._set("requested", f"{pair} is being prepared; nothing queued after it")
            elif self._preparing is not None:
                self._wanted = pair
                state = self._set("queued", f"queued {pair}: it is prepared once {self._preparing} is ready")
            else:
                self._wanted = pair
                state = self._set("requested", f"requested {pair}")
                self._cv.notify_all()
        self.on_change(state)
        return state

    def wait_idle(self, timeout: float) -> bool:
        """Wait until :attr:`idle` (at most ``timeout`` [s]); True if so."""
        with self._cv:
            return self._cv.wait_for(self._settled, timeout)

    def close(self, timeout: float = 5.0) -> None:
        """Stop the worker once its current preparation ends (a preparation cannot be interrupted)."""
        with self._cv:
            self._closed = True
            self._wanted = None
            self._cv.notify_all()
        self.thread.join(timeout)

    # -- the worker ---------------------------------------------------------------------------
    def _set(self, last: str, message: str, error: bool = False) -> SwitchState:
        """A new state (call with ``_cv`` held)."""
        self.state = SwitchState(self.running(), self._preparing, self._wanted, last, message, error)
        return self.state

    def _work(self) -> None:
        while True:
            with self._cv:
                self._cv.wait_for(lambda: self._wanted is not None or self._closed)
                if self._closed:
                    return
                pair, self._wanted, self._busy = self._wanted, None, True
                if pair == self.running():
                    state = self._set("unchanged", f"{pair} is running")
                    pair = None
                else:
                    self._preparing = pair
                    state = self._set("preparing", f"preparing {pair} ...")
            self.on_change(state)
            if pair is not None:
                last, message, error = self._switch(pair)
                with self._cv:
                    self._preparing = None
                    state = self._set(last, message, error)
                self.on_change(state)
            with self._cv:
                self._busy = False
                self._cv.notify_all()

    def _switch(self, pair: Pair) -> tuple[str, str, bool]:
        """Prepare ``pair`` and make it run; (last, message, error). Any failure is reported."""
        try:
            changes = self.changes_of(pair)
            self.live.prepare(changes, replace=("rcm",))
            with self.lock:
                self.live.change("switch", changes, str(pair), replace=("rcm",))
        except (ConfigError, ValueError) as e:
            return "failed", f"not applied: {pair}: {e}", True
        except Exception as e:  # noqa: BLE001 - a failed preparation is reported; the session goes on
            return "failed", f"not applied: {pair}: {type(e).__name__}: {e}", True
        return "running", f"switch: {pair} runs", False
