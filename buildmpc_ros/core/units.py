"""Time units in seconds, the project's one definition of them.

Every duration in the code is in seconds (``step_s``, ``horizon_s``); these name the
multiples so that no module writes ``86400`` by hand.
"""

from __future__ import annotations

MINUTE_S = 60.0
HOUR_S = 3600.0
DAY_S = 86400.0
WEEK_S = 7 * DAY_S
YEAR_S = 365 * DAY_S

__all__ = ["DAY_S", "HOUR_S", "MINUTE_S", "WEEK_S", "YEAR_S"]
