"""rcmbench: a benchmark for RCM-constrained image-based visual servoing of laparoscope holders."""

from rcmbench.api import Result, run
from rcmbench.config import ConfigError, load_scenario, validate_scenario

__all__ = ["ConfigError", "Result", "load_scenario", "run", "validate_scenario"]
__version__ = "0.1.0"
