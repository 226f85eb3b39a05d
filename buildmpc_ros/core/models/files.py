"""Model files: one NumPy ``.npz`` archive, arrays only, no pickle.

Layout of a model file:

- ``__meta__``: a ``uint8`` array holding UTF-8 JSON::

      {"format": "buildmpc-model", "format_version": 1, "family": "armax",
       "room_names": [...], "step_s": 1800.0, "arrays": [names...],
       "description": {... the model's own description: actuator, lags, feature names,
                       site, neighbours, training rows / time range / fit time ...}}

- one numeric array per name in ``"arrays"`` (coefficients; for networks the state-dict
  tensors; for forests each tree's children, split features, thresholds and leaf
  regression coefficients).

Loading never executes code from the file: every member's ``.npy`` header is read and checked
first (numeric dtype, declared size consistent with the stored bytes and below a limit), then
the arrays are read with ``np.load(allow_pickle=False)`` and the model is rebuilt by its
``from_arrays``, which checks every shape. Anything wrong raises one ``ValueError`` that says
what.
"""

from __future__ import annotations

import importlib
import json
import math
import os
import tempfile
import zipfile
import zlib
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from buildmpc_ros.core.models.base import DynamicsModel
from buildmpc_ros.core.models.features import SITE_TOLERANCE_DEG, Site

if TYPE_CHECKING:
    from buildmpc_ros.core.config import LoopConfig

FORMAT_NAME = "buildmpc-model"
FORMAT_VERSION = 1
META_KEY = "__meta__"
MAX_META_BYTES = 64 * 1024 * 1024
MAX_ARRAY_BYTES = 4 * 1024**3
MAX_TOTAL_BYTES = 8 * 1024**3
MAX_MEMBERS = 200_000

# family -> (module, class); imported on demand so that loading an ARMAX model does not
# import PyTorch.
MODEL_CLASSES = {
    "armax": ("buildmpc_ros.core.models.armax", "ArmaxModel"),
    "rf": ("buildmpc_ros.core.models.forest", "ForestModel"),
    "picnn": ("buildmpc_ros.core.models.icnn", "IcnnModel"),
    "ficnn": ("buildmpc_ros.core.models.icnn", "IcnnModel"),
}


def model_class(family: str) -> type[DynamicsModel]:
    """The class implementing ``family``; ``ValueError`` for an unknown family."""
    if family not in MODEL_CLASSES:
        raise ValueError(f"unknown model family {family!r}; known: {sorted(MODEL_CLASSES)}")
    module, name = MODEL_CLASSES[family]
    return getattr(importlib.import_module(module), name)


def save_model(model: DynamicsModel, path: str | os.PathLike) -> None:
    """Write ``model`` to ``path`` (exactly that name; written to a temporary file first and
    moved into place, so a reader never sees half a file)."""
    description, arrays = model.to_arrays()
    for name, array in arrays.items():
        if not isinstance(name, str) or not name or name == META_KEY or "/" in name:
            raise ValueError(f"invalid array name {name!r}")
        if np.asarray(array).dtype.kind not in "biuf":
            raise ValueError(f"array {name!r} must be numeric, got {np.asarray(array).dtype}")
    meta = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "family": model.family,
        "room_names": list(model.room_names),
        "step_s": model.step_s,
        "arrays": sorted(arrays),
        "description": description,
    }
    text = json.dumps(meta, allow_nan=False, sort_keys=True).encode("utf-8")
    payload = {META_KEY: np.frombuffer(text, dtype=np.uint8)}
    payload.update({name: np.ascontiguousarray(a) for name, a in arrays.items()})
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "wb") as handle:
            np.savez(handle, **payload)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def load_model(
    path: str | os.PathLike,
    *,
    room_names: list[str] | None = None,
    step_s: float | None = None,
    site: Site | None = None,
) -> DynamicsModel:
    """Read a model file and check it against the rooms and step it will be used with.

    Parameters
    ----------
    path : path of the ``.npz`` file
    room_names : list of str, optional
        Rooms (in order) the model must predict.
    step_s : float, optional
        Control step the model must be identified for, s.
    site : Site, optional
        Where the building is. A model identified farther than ``SITE_TOLERANCE_DEG`` away
        is refused: its solar features and coefficients belong to another place and climate.

    Raises
    ------
    ValueError
        Not a model file, truncated or corrupt, unsupported ``format_version``, unknown
        family, rooms, step or site that do not match, arrays with wrong shapes or
        implausible sizes.
    FileNotFoundError
        No file at ``path``.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no model file at {path}")
    try:
        headers = _check_members(path)
        with np.load(path, allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in headers}
    except ValueError as error:
        raise ValueError(f"{path}: not a valid model file: {error}") from None
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, KeyError) as error:
        raise ValueError(
            f"{path}: not a valid model file (corrupt or truncated): {error}"
        ) from None
    meta = _parse_meta(arrays.pop(META_KEY), path)
    family = meta["family"]
    cls = model_class(family)
    names_in_file = set(arrays)
    declared = set(meta.get("arrays", []))
    if names_in_file != declared:
        missing = sorted(declared - names_in_file)
        extra = sorted(names_in_file - declared)
        raise ValueError(
            f"{path}: arrays do not match the description (missing {missing}, unexpected {extra})"
        )
    description = meta["description"]
    if not isinstance(description, dict):
        raise ValueError(f"{path}: description must be a JSON object")
    for key in ("room_names", "step_s", "family"):
        if description.get(key) != meta[key]:
            raise ValueError(f"{path}: description and header disagree on {key}")
    _check_rooms(meta["room_names"], room_names, path)
    if step_s is not None and not math.isclose(float(step_s), meta["step_s"], rel_tol=1e-9):
        raise ValueError(
            f"{path}: model is identified for step_s = {meta['step_s']} s, not {step_s} s"
        )
    try:
        model = cls.from_arrays(description, arrays)
    except (KeyError, TypeError, IndexError, ValueError, RuntimeError) as error:
        raise ValueError(f"{path}: invalid {family} model: {error}") from None
    if site is not None:
        _check_site(model.site, site, path)
    return model


def load_model_for(path: str | os.PathLike, config: LoopConfig) -> DynamicsModel:
    """``load_model`` checked against the rooms, control step and site of ``config``."""
    building = config.building
    site = Site(building.latitude_deg, building.longitude_deg, building.altitude_m)
    return load_model(path, room_names=config.room_names, step_s=config.step_s, site=site)


def _check_members(path: Path) -> list[str]:
    """Check every member's .npy header before anything is loaded; return the array names."""
    names: list[str] = []
    total = 0
    with zipfile.ZipFile(path) as archive:
        infos = archive.infolist()
        if len(infos) > MAX_MEMBERS:
            raise ValueError(f"{len(infos)} members, more than {MAX_MEMBERS}")
        for info in infos:
            if not info.filename.endswith(".npy"):
                raise ValueError(f"unexpected member {info.filename!r}")
            name = info.filename[: -len(".npy")]
            if name in names:
                raise ValueError(f"duplicate member {info.filename!r}")
            with archive.open(info) as member:
                version = np.lib.format.read_magic(member)
                if version == (1, 0):
                    shape, _, dtype = np.lib.format.read_array_header_1_0(member)
                elif version in ((2, 0), (3, 0)):
                    shape, _, dtype = np.lib.format.read_array_header_2_0(member)
                else:
                    raise ValueError(f"member {name!r}: unsupported .npy version {version}")
                header_bytes = member.tell()
            if dtype.hasobject or dtype.kind not in "biuf":
                raise ValueError(
                    f"member {name!r} has dtype {dtype}: only numeric arrays "
                    "are accepted (no pickled objects)"
                )
            size = math.prod(int(d) for d in shape) * dtype.itemsize
            limit = MAX_META_BYTES if name == META_KEY else MAX_ARRAY_BYTES
            if size > limit:
                raise ValueError(f"member {name!r} declares {size} bytes, above {limit}")
            if header_bytes + size != info.file_size:
                raise ValueError(
                    f"member {name!r} declares shape {shape} of {dtype} but stores "
                    f"{info.file_size - header_bytes} data bytes"
                )
            total += size
            if total > MAX_TOTAL_BYTES:
                raise ValueError(f"arrays total more than {MAX_TOTAL_BYTES} bytes")
            names.append(name)
    if META_KEY not in names:
        raise ValueError(f"no {META_KEY} member")
    return names


def _parse_meta(raw: np.ndarray, path: Path) -> dict[str, Any]:
    if raw.dtype != np.uint8 or raw.ndim != 1:
        raise ValueError(f"{path}: {META_KEY} must be a 1-D uint8 array")
    try:
        meta = json.loads(raw.tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"{path}: {META_KEY} is not UTF-8 JSON: {error}") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        raise ValueError(f"{path}: not a {FORMAT_NAME} file")
    version = meta.get("format_version")
    if version != FORMAT_VERSION:
        raise ValueError(
            f"{path}: unsupported format_version {version!r} (this software reads {FORMAT_VERSION})"
        )
    family = meta.get("family")
    if family not in MODEL_CLASSES:
        raise ValueError(f"{path}: unknown model family {family!r}; known: {sorted(MODEL_CLASSES)}")
    rooms = meta.get("room_names")
    if not (isinstance(rooms, list) and rooms and all(isinstance(r, str) for r in rooms)):
        raise ValueError(f"{path}: room_names must be a non-empty list of strings")
    step = meta.get("step_s")
    if isinstance(step, bool) or not isinstance(step, int | float) or not step > 0:
        raise ValueError(f"{path}: step_s must be a positive number, got {step!r}")
    if not isinstance(meta.get("arrays", []), list):
        raise ValueError(f"{path}: arrays must be a list of names")
    return meta


def _check_site(model_site: Site, building_site: Site, path: Path) -> None:
    if not model_site.same_site(building_site):
        raise ValueError(
            f"{path}: model was identified at {model_site.latitude_deg:.2f}°, "
            f"{model_site.longitude_deg:.2f}°, the building is at "
            f"{building_site.latitude_deg:.2f}°, {building_site.longitude_deg:.2f}° "
            f"(tolerance {SITE_TOLERANCE_DEG:g}°): train a model on this site's data "
            "(buildmpc train)"
        )


def _check_rooms(model_rooms: list[str], wanted: list[str] | None, path: Path) -> None:
    if wanted is None or list(wanted) == list(model_rooms):
        return
    missing = [r for r in wanted if r not in model_rooms]
    extra = [r for r in model_rooms if r not in wanted]
    if missing or extra:
        raise ValueError(
            f"{path}: model rooms {model_rooms} do not match {list(wanted)}: "
            f"not in the model {missing}, only in the model {extra}"
        )
    raise ValueError(f"{path}: model rooms are in the order {model_rooms}, expected {list(wanted)}")
