"""Tests of model files: exact round trips and refusal of anything that is not a model."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
from two_rooms import two_room_dataset

from buildmpc_ros.core.models.evaluation import make_model
from buildmpc_ros.core.models.features import SITE_TOLERANCE_DEG, Site
from buildmpc_ros.core.models.files import FORMAT_NAME, META_KEY, load_model, save_model
from buildmpc_ros.core.types import MODE_HEATING, Dataset, Forecast

STEP_S = 1800.0
ROOMS = ["living", "bed"]
SETTINGS = {
    "armax": {"delta": 2, "tau": 6},
    "rf": {"horizon_max": 3, "n_trees": 3, "min_samples_leaf": 40},
    "picnn": {"hidden": (6,), "epochs": 2, "batch_size": 64},
    "ficnn": {"hidden": (6, 4), "epochs": 2, "batch_size": 64},
}


def synthetic_dataset(rows: int = 500, seed: int = 0) -> Dataset:
    return two_room_dataset(
        rows,
        seed,
        room_names=("living", "bed"),
        start_s=1.65e9,
        ambient_mean_c=4.0,
        power_w=(1400.0, 900.0),
        loss_per_step=0.05,
        coupling_per_step=0.02,
        solar_k_per_w_m2=2e-4,
        heating_k_per_kwh=1.0,
        noise_k=0.01,
        initial_c=20.5,
        supply_c=34.0,
    )


@pytest.fixture(scope="module")
def data():
    return synthetic_dataset()


@pytest.fixture(scope="module")
def models(data):
    fitted = {}
    for family, settings in SETTINGS.items():
        model = make_model(family, ROOMS, STEP_S, **settings)
        model.fit(data)
        fitted[family] = model
    return fitted


def horizon(data: Dataset, t0: int = 300, n: int = 3) -> tuple[Dataset, Forecast, np.ndarray]:
    history = data.select(slice(t0 - 3, t0 + 1))
    forecast = Forecast(
        time_s=data.time_s[t0 : t0 + n],
        step_s=STEP_S,
        ambient_c=data.ambient_c[t0 + 1 : t0 + n + 1],
        ghi_w_m2=data.ghi_w_m2[t0 + 1 : t0 + n + 1],
        supply_c=34.0,
        mode=MODE_HEATING,
    )
    duty = np.random.default_rng(t0).uniform(0, 1, (n, 2))
    return history, forecast, duty


def read_members(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as archive:
        return {name: archive[name] for name in archive.files}


def write_members(path: Path, members: dict[str, bytes | np.ndarray]) -> None:
    """Write an .npz by hand (raw bytes allowed) to craft broken files."""
    with zipfile.ZipFile(path, "w") as archive:
        for name, value in members.items():
            if isinstance(value, np.ndarray):
                buffer = io.BytesIO()
                np.lib.format.write_array(buffer, value, allow_pickle=value.dtype.hasobject)
                value = buffer.getvalue()
            archive.writestr(f"{name}.npy", value)


def meta_of(members: dict[str, np.ndarray]) -> dict:
    return json.loads(members[META_KEY].tobytes().decode("utf-8"))


def with_meta(members: dict[str, np.ndarray], meta: dict) -> dict[str, np.ndarray]:
    out = dict(members)
    out[META_KEY] = np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8)
    return out


@pytest.fixture
def armax_file(models, tmp_path):
    path = tmp_path / "armax.npz"
    save_model(models["armax"], path)
    return path


@pytest.mark.parametrize("family", list(SETTINGS))
def test_round_trip_is_bit_identical(family, models, data, tmp_path):
    model = models[family]
    path = tmp_path / f"{family}.model"  # any name: the file is written exactly there
    save_model(model, path)
    assert path.exists() and [p.name for p in tmp_path.iterdir()] == [path.name]
    loaded = load_model(path, room_names=ROOMS, step_s=STEP_S)
    assert type(loaded) is type(model) and loaded.family == family
    history, forecast, duty = horizon(data)
    np.testing.assert_array_equal(
        loaded.predict(history, forecast, duty), model.predict(history, forecast, duty)
    )
    starts = model.valid_starts(data, 2)[::25]
    np.testing.assert_array_equal(
        loaded.predict_windows(data, starts, 2), model.predict_windows(data, starts, 2)
    )
    if model.is_affine:
        a, b = model.affine(history, forecast), loaded.affine(history, forecast)
        np.testing.assert_array_equal(a.offset_c, b.offset_c)
        np.testing.assert_array_equal(a.gain_c, b.gain_c)
    original, again = model.to_arrays()[1], loaded.to_arrays()[1]
    assert sorted(original) == sorted(again)
    for name, array in original.items():
        np.testing.assert_array_equal(array, again[name], err_msg=name)


def test_file_is_plain_npz_with_a_json_description(models, armax_file):
    members = read_members(armax_file)  # allow_pickle=False reads every member
    assert members[META_KEY].dtype == np.uint8
    meta = meta_of(members)
    assert meta["format"] == FORMAT_NAME and meta["format_version"] == 1
    assert meta["family"] == "armax" and meta["room_names"] == ROOMS
    assert meta["step_s"] == STEP_S
    description = meta["description"]
    assert description["actuator"] == "energy"
    assert description["delta"] == 2 and description["tau"] == 6
    assert len(description["feature_names"]) == (2 + 1) * (4 + 6)
    assert set(description["site"]) == {"latitude_deg", "longitude_deg", "altitude_m"}
    training = description["training"]
    assert training["rows"] == 500 and training["time_end_s"] > training["time_start_s"]
    assert training["fit_time_s"] >= 0
    assert all(members[name].dtype.kind in "biuf" for name in members)


def test_wrong_rooms_and_step_are_refused(armax_file):
    with pytest.raises(ValueError, match=r"not in the model \['kitchen'\]"):
        load_model(armax_file, room_names=["living", "kitchen"])
    with pytest.raises(ValueError, match="order"):
        load_model(armax_file, room_names=["bed", "living"])
    with pytest.raises(ValueError, match="step_s"):
        load_model(armax_file, step_s=900.0)


def test_model_from_another_site_is_refused(armax_file):
    trained = load_model(armax_file).site
    nearby = Site(trained.latitude_deg + SITE_TOLERANCE_DEG / 2, trained.longitude_deg, 0.0)
    assert load_model(armax_file, site=nearby).site == trained
    denver = Site(39.74, -105.18, 1829.0)
    with pytest.raises(ValueError, match=r"identified at .* train a model"):
        load_model(armax_file, site=denver)
    east = Site(trained.latitude_deg, trained.longitude_deg + 2 * SITE_TOLERANCE_DEG, 0.0)
    with pytest.raises(ValueError, match="the building is at"):
        load_model(armax_file, site=east)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"format_version": 2}, "format_version"),
        ({"format": "other"}, "not a buildmpc-model"),
        ({"family": "lstm"}, "unknown model family"),
    ],
)
def test_wrong_header_is_refused(armax_file, tmp_path, change, message):
    members = read_members(armax_file)
    meta = meta_of(members)
    meta.update(change)
    path = tmp_path / "bad.npz"
    write_members(path, with_meta(members, meta))
    with pytest.raises(ValueError, match=message):
        load_model(path)


def test_wrong_feature_definition_is_refused(armax_file, tmp_path):
    members = read_members(armax_file)
    meta = meta_of(members)
    meta["description"]["tau"] = 9  # arrays and names are for tau = 6
    path = tmp_path / "tau.npz"
    write_members(path, with_meta(members, meta))
    with pytest.raises(ValueError, match="feature definition"):
        load_model(path)
    meta = meta_of(members)
    meta["description"]["actuator"] = "valve"
    write_members(path, with_meta(members, meta))
    with pytest.raises(ValueError, match="feature definition"):
        load_model(path)


def test_wrong_array_shapes_and_missing_arrays_are_refused(armax_file, tmp_path):
    members = read_members(armax_file)
    path = tmp_path / "shape.npz"
    broken = dict(members)
    broken["armax.theta"] = members["armax.theta"][:, :-1]
    write_members(path, broken)
    with pytest.raises(ValueError, match="shape"):
        load_model(path)
    broken = dict(members)
    broken["armax.theta"] = np.full_like(members["armax.theta"], np.nan)
    write_members(path, broken)
    with pytest.raises(ValueError, match="finite"):
        load_model(path)
    broken = dict(members)
    del broken["armax.theta"]
    write_members(path, broken)
    with pytest.raises(ValueError, match="missing"):
        load_model(path)


def test_truncated_and_foreign_files_are_refused(armax_file, tmp_path):
    raw = armax_file.read_bytes()
    for size in (len(raw) // 2, len(raw) - 30, 100):
        cut = tmp_path / f"cut{size}.npz"
        cut.write_bytes(raw[:size])
        with pytest.raises(ValueError, match="not a valid model file"):
            load_model(cut)
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(np.random.default_rng(0).bytes(4096))
    with pytest.raises(ValueError, match="not a valid model file"):
        load_model(garbage)
    plain = tmp_path / "plain.npy"
    np.save(plain, np.arange(5.0))
    with pytest.raises(ValueError, match="not a valid model file"):
        load_model(plain)
    flipped = bytearray(raw)
    flipped[len(raw) // 2] ^= 0xFF  # a corrupt byte inside an array: CRC mismatch
    corrupt = tmp_path / "corrupt.npz"
    corrupt.write_bytes(bytes(flipped))
    with pytest.raises(ValueError, match="not a valid model file"):
        load_model(corrupt)
    not_json = tmp_path / "json.npz"
    members = read_members(armax_file)
    members[META_KEY] = np.frombuffer(b"\xff{not json", dtype=np.uint8)
    write_members(not_json, members)
    with pytest.raises(ValueError, match="JSON"):
        load_model(not_json)
    with pytest.raises(FileNotFoundError):
        load_model(tmp_path / "absent.npz")


class _Payload:
    """Unpickling this would create a file: proof that nothing was unpickled."""

    marker = ""

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_pickle_bearing_member_is_refused_without_unpickling(armax_file, tmp_path):
    marker = tmp_path / "unpickled.txt"
    payload = _Payload()
    payload.marker = str(marker)
    members = read_members(armax_file)
    members["armax.theta"] = np.array([payload], dtype=object)
    path = tmp_path / "pickle.npz"
    write_members(path, members)
    with pytest.raises(ValueError, match="object|pickle"):
        load_model(path)
    assert not marker.exists()


def test_huge_declared_size_is_refused(armax_file, tmp_path):
    members: dict[str, bytes | np.ndarray] = dict(read_members(armax_file))
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": (2**40,)}
    )
    members["armax.theta"] = header.getvalue() + b"\x00" * 64
    path = tmp_path / "huge.npz"
    write_members(path, members)
    with pytest.raises(ValueError, match="declares"):
        load_model(path)
    short = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        short, {"descr": "<f8", "fortran_order": False, "shape": (10,)}
    )
    members["armax.theta"] = short.getvalue()
    write_members(path, members)
    with pytest.raises(ValueError, match="declares"):
        load_model(path)  # 10 values declared, none stored


def test_network_with_negative_convex_weights_is_refused(models, tmp_path):
    path = tmp_path / "picnn.npz"
    save_model(models["picnn"], path)
    members = read_members(path)
    name = next(n for n in members if n.startswith("icnn.0.params.wx"))
    members[name] = -np.abs(members[name]) - 1.0
    write_members(path, members)
    with pytest.raises(ValueError, match="negative"):
        load_model(path)


def test_malformed_forest_is_refused(models, tmp_path):
    path = tmp_path / "rf.npz"
    save_model(models["rf"], path)
    members = read_members(path)
    left = members["rf.0.1.left"].copy()
    split = np.flatnonzero(left != np.arange(left.size))[0]
    left[split] = split  # a split node pointing at itself
    members["rf.0.1.left"] = left
    write_members(path, members)
    with pytest.raises(ValueError, match="malformed"):
        load_model(path)
    members["rf.0.1.left"] = np.full_like(left, left.size + 5)
    write_members(path, members)
    with pytest.raises(ValueError, match="out of range"):
        load_model(path)


def test_unfitted_model_cannot_be_saved(tmp_path):
    with pytest.raises(ValueError, match="not fitted"):
        save_model(make_model("armax", ROOMS, STEP_S), tmp_path / "x.npz")
    assert list(tmp_path.iterdir()) == []
