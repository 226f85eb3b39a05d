"""The study's weekly folds, training draws and task seeds."""

from __future__ import annotations

import numpy as np
from study_datasets import constant_dataset

from buildmpc_ros.tools.study.data import MIN_WEEK_FRACTION, training_weeks, week_index
from buildmpc_ros.tools.study.tasks import task_seed


def test_week_index_counts_from_the_first_row_and_drops_a_short_last_week():
    time_s = 1.7e9 + 1800.0 * np.arange(2 * 336 + 48)  # two weeks and one day
    week = week_index(constant_dataset(time_s))
    np.testing.assert_array_equal(week[:336], 0)
    np.testing.assert_array_equal(week[336:672], 1)
    np.testing.assert_array_equal(week[672:], -1)


def test_training_weeks_are_deterministic_distinct_and_seeded():
    weeks = np.arange(52)
    first = training_weeks(weeks, 8, 0, 0)
    assert first.size == 8 and np.unique(first).size == 8 and np.all(np.diff(first) > 0)
    np.testing.assert_array_equal(first, training_weeks(weeks, 8, 0, 0))
    assert not np.array_equal(first, training_weeks(weeks, 8, 1, 0))
    assert not np.array_equal(first, training_weeks(weeks, 8, 0, 1))
    assert task_seed(0, 1, 2, "rf") == task_seed(0, 1, 2, "rf") != task_seed(0, 1, 2, "picnn")


def test_a_week_needs_the_minimum_fraction_of_its_rows():
    rows = int(336 * MIN_WEEK_FRACTION)
    time_s = 1.7e9 + 1800.0 * np.arange(336 + rows)
    assert np.all(week_index(constant_dataset(time_s))[336:] == 1)
    week = week_index(constant_dataset(time_s[:-1]))
    assert np.all(week[336:] == -1)
