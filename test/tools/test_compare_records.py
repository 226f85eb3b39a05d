"""The typed records of ``buildmpc compare`` write the keys of the committed ``results.json``,
and the cache keys are those the tool has always written."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from buildmpc_ros.core.config import LoopConfig, parse_time
from buildmpc_ros.core.metrics import J_PER_KWH
from buildmpc_ros.core.types import MODE_HEATING, Dataset
from buildmpc_ros.core.units import DAY_S
from buildmpc_ros.tools import compare
from buildmpc_ros.tools.compare.report import is_close_to_oracle
from buildmpc_ros.tools.compare.tables import CSV_COLUMNS, csv_row

COMMITTED = Path(__file__).resolve().parents[2] / "results" / "comparison" / "results.json"


def _output(controller: str, energy_scale: float, seed: int) -> compare.RunOutput:
    config = LoopConfig()
    rooms = list(config.room_names)
    rows = 96
    rng = np.random.default_rng(seed)
    time_s = parse_time("2025-01-13") + config.step_s * np.arange(rows)
    energy = energy_scale * rng.uniform(0.0, 2e6, (rows, len(rooms)))
    data = Dataset(
        room_names=rooms,
        step_s=config.step_s,
        time_s=time_s,
        temperature_c=rng.normal(21.0, 1.5, (rows, len(rooms))),
        ambient_c=np.full(rows, 3.0),
        ghi_w_m2=np.zeros(rows),
        energy_j=energy,
        duty=rng.uniform(0.0, 1.0, (rows, len(rooms))),
        supply_c=np.full(rows, 35.0),
        mode=np.full(rows, MODE_HEATING),
    )
    decisions = [
        {"solve_time_s": 0.01 * (k + 1), "fallback": k % 10 == 0, "fallback_reason": f"got {k}"}
        for k in range(rows)
    ]
    return compare.RunOutput(
        controller, "heating", data, data.duty, decisions, 1.01 * energy, wall_s=1.0
    )


def _summaries() -> dict:
    config = LoopConfig()
    runs = {
        ("hysteresis", "heating"): _output("hysteresis", 1.0, 1),
        ("armax", "heating"): _output("armax", 0.7, 2),
        ("oracle", "heating"): _output("oracle", 0.6, 3),
    }
    return compare.add_comparisons({k: compare.run_summary(o, config) for k, o in runs.items()})


def test_run_summary_writes_the_committed_keys_and_its_numbers():
    summaries = _summaries()
    armax = summaries[("armax", "heating")]
    record = armax.to_json()
    committed = json.loads(COMMITTED.read_text())
    armax_committed = next(r for r in committed["runs"] if r["controller"] == "armax")
    assert list(record) == list(armax_committed)
    assert list(record["rooms"]) == list(armax_committed["rooms"])
    # The oracle is compared with no one: no distance to itself.
    assert "vs_oracle" not in summaries[("oracle", "heating")].to_json()
    energy = _output("armax", 0.7, 2).dataset.energy_j
    assert record["heating_kwh"] == pytest.approx(energy.sum() / J_PER_KWH)
    assert record["true_heating_kwh"] == pytest.approx(1.01 * energy.sum() / J_PER_KWH)
    assert record["days"] == pytest.approx(96 * 1800.0 / DAY_S)
    assert record["violation_below_kh"] + record["violation_above_kh"] == pytest.approx(
        record["violation_kh"]
    )
    assert record["fallback_steps"] == 10 and record["control_steps"] == 96
    assert record["fallback_reasons"] == {"got #": 10}
    base = summaries[("hysteresis", "heating")]
    assert armax.savings["hysteresis"] == pytest.approx(1.0 - armax.heating_kwh / base.heating_kwh)
    oracle = summaries[("oracle", "heating")]
    assert armax.vs_oracle.energy_kwh == pytest.approx(armax.heating_kwh - oracle.heating_kwh)
    assert not is_close_to_oracle(armax)  # 0.7 / 0.6 of the energy: 17 % more
    row = dict(zip(CSV_COLUMNS, csv_row(armax), strict=True))
    assert row["saving_vs_hysteresis"] == armax.savings["hysteresis"]
    assert row["saving_vs_hysteresis_schedule"] == ""
    assert row["energy_minus_oracle_kwh"] == armax.vs_oracle.energy_kwh


def test_degree_day_analysis_writes_the_committed_keys():
    committed = json.loads(COMMITTED.read_text())["degree_solar_days"]["heating"]["total"]
    rng = np.random.default_rng(4)
    ambient, irradiation = rng.uniform(-5.0, 12.0, 10), rng.uniform(0.5, 4.0, 10)
    energy = 2.0 * (18.0 - ambient) - 1.0 * irradiation + 3.0
    days = compare.DailySamples(np.arange(10.0), {"total": energy}, ambient, irradiation)
    record = compare.degree_day_analysis({"hysteresis": days}, "heating").to_json()
    assert list(record) == list(committed)
    assert list(record["fits"]["hysteresis"]) == list(committed["fits"]["hysteresis"])
    assert list(record["lines"]["hysteresis"]) == list(committed["lines"]["hysteresis"])


def _expected_digest(payload) -> str:
    """The cache keys' digest: SHA-256 of the canonical JSON, 12 hex digits."""
    text = json.dumps(payload, sort_keys=True, default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:12]


def _keys(config, options, tmp_path, quick):
    task = compare.RunTask("hysteresis", "heating", parse_time("2025-01-13"), 2.0, 1, None)
    models = [
        compare.cache.model_path(
            tmp_path,
            family,
            "x_abc.csv",
            compare.model_hyperparameters(family, quick, config.horizon_steps, 0),
        ).name
        for family in compare.MODEL_FAMILIES
    ]
    return compare.training_key(config, options), models, compare.run_key(config, task)


@pytest.mark.parametrize("quick", [False, True])
def test_cache_keys_are_what_the_runs_depend_on_including_the_code(quick, tmp_path, monkeypatch):
    config = LoopConfig()
    options = compare.CompareOptions(quick=quick, train_days=4.0 if quick else 365.0)
    code = compare.cache.code_digest()
    payload = {
        "config": config.to_dict(),
        "chunks": options.training_chunks(),
        "warmup_days": compare.WARMUP_DAYS,
        "seed": options.seed,
        "controller": "hysteresis",
        "code": code,
    }
    training, models, run_stem = _keys(config, options, tmp_path, quick)
    assert training.endswith("_" + _expected_digest(payload))
    for family, name in zip(compare.MODEL_FAMILIES, models, strict=True):
        hyper = compare.model_hyperparameters(family, quick, config.horizon_steps, 0)
        assert (
            name == f"{family}_abc_{_expected_digest({'hyperparameters': hyper, 'code': code})}.npz"
        )
    run = {
        "config": config.to_dict(),
        "controller": "hysteresis",
        "start_s": parse_time("2025-01-13"),
        "days": 2.0,
        "seed": 1,
        "model": None,
        "mpc": repr(compare.mpc_settings()),
        "code": code,
    }
    assert run_stem.endswith("_" + _expected_digest(run))
    # Other code: every key changes, so --resume never reuses what other code computed.
    monkeypatch.setattr(compare.cache, "code_digest", lambda: "another")
    other = _keys(config, options, tmp_path, quick)
    assert other[0] != training and other[2] != run_stem
    assert not set(other[1]) & set(models)
