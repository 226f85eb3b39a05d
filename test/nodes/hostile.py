"""Hypothesis strategies of hostile message contents, shared by the hostile-input tests."""

from __future__ import annotations

import math

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from buildmpc_ros.core.config import LoopConfig

ROOMS = LoopConfig().room_names
T0 = 1_736_467_200.0
FAR_FUTURE = 1_999_999_800.0  # 2033, a control instant
SETTINGS = settings(
    max_examples=25, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True
)

floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 0.0]),
)
names = st.lists(
    st.one_of(st.sampled_from(ROOMS), st.text(min_size=0, max_size=8)), min_size=0, max_size=6
)


def stamps(*extremes: float) -> st.SearchStrategy[float]:
    """Header stamps, s: the test's instant, anything a ``Time`` holds, and ``extremes``."""
    return st.one_of(
        st.just(T0),
        st.floats(min_value=0, max_value=2**31 - 2),
        st.sampled_from([0.0, *extremes]),
    )
