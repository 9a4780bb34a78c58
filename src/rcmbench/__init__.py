"""rcmbench: a benchmark for RCM-constrained image-based visual servoing of laparoscope holders.

``import rcmbench`` is light: the config layer only. ``rcmbench.run`` and ``rcmbench.Result``
(the simulator, pinocchio, the engine) load on first use.
"""

from rcmbench.config import ConfigError, load_scenario, validate_scenario

__all__ = ["ConfigError", "Result", "load_scenario", "run", "validate_scenario"]
__version__ = "0.1.0"


def __getattr__(name: str):
    if name in ("run", "Result"):
        from rcmbench import api

        return getattr(api, name)
    raise AttributeError(f"module 'rcmbench' has no attribute '{name}'")
