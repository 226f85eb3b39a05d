"""The models of the sample-efficiency study: the paper's families and its ARMAX variants."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from buildmpc_ros.tools.train import HOUR_STEPS

DEFAULT_SIZES = (1, 2, 4, 8, 16, 32)
DEFAULT_FAMILIES = ("armax", "rf", "picnn")
KNOWN_FAMILIES = ("armax", "rf", "picnn", "ficnn")
NETWORK_FAMILIES = ("picnn", "ficnn")


@dataclass(frozen=True)
class StudyModel:
    """One model of the study.

    Attributes
    ----------
    name : str
        Key in the tables and files.
    label : str
        Legend text.
    family : str
    hyperparameters : dict
        Keyword arguments of the model class (``seed`` is set per task where the family
        takes one).
    """

    name: str
    label: str
    family: str
    hyperparameters: dict[str, Any] = field(default_factory=dict)

    @property
    def seeded(self) -> bool:
        return self.family != "armax"

    @property
    def cost(self) -> float:
        """Rough relative fit cost per training week (orders the tasks for load balance)."""
        if self.family in NETWORK_FAMILIES:
            return 10.0
        if self.family == "rf":
            return 2.0
        return 2.0 if self.hyperparameters.get("fit_method") == "lasso" else 0.1

    def plain_hyperparameters(self) -> dict[str, Any]:
        """The hyperparameters as JSON has them (tuples as lists)."""
        return {
            k: (list(v) if isinstance(v, tuple) else v) for k, v in self.hyperparameters.items()
        }

    def to_json(self) -> dict[str, Any]:
        """The entry of this model under ``models`` in ``study.json``."""
        return {
            "label": self.label,
            "family": self.family,
            "hyperparameters": self.plain_hyperparameters(),
        }


def paper_models(quick: bool = False) -> dict[str, StudyModel]:
    """The models of the paper's first figure (and FICNN), keyed by family.

    ARMAX: δ = 3, τ = 9, actuator energy, NNLS (positive coefficients). RF: 200 trees, 200
    samples per leaf, per-step forests up to one hour. PICNN/FICNN: the core's defaults (two
    hidden layers of 12, about 1200 parameters per room; the paper: about 1000). ``quick``:
    small forests and networks for tests.
    """
    rf: dict[str, Any] = {"n_trees": 200, "min_samples_leaf": 200}
    icnn: dict[str, Any] = {}
    if quick:
        rf = {"n_trees": 8, "min_samples_leaf": 50}
        icnn = {"hidden": (6,), "epochs": 15, "patience": 5}
    armax = {"delta": 3, "tau": 9, "actuator": "energy", "fit_method": "nnls"}
    return {
        "armax": StudyModel("armax", "ARMAX (positive, energy)", "armax", armax),
        "rf": StudyModel(
            "rf",
            "RF (linear leaves)",
            "rf",
            {**rf, "horizon_max": HOUR_STEPS, "n_jobs": 1, "actuator": "energy"},
        ),
        "picnn": StudyModel("picnn", "PICNN", "picnn", {**icnn, "actuator": "energy"}),
        "ficnn": StudyModel("ficnn", "FICNN", "ficnn", {**icnn, "actuator": "energy"}),
    }


def armax_variants() -> list[StudyModel]:
    """The paper's second figure (three actuator inputs without positivity, energy with
    positivity) and, beyond the paper, positivity with stability and the positive Lasso."""
    base = {"delta": 3, "tau": 9}
    return [
        StudyModel(
            "armax_energy_lstsq",
            "energy, no positivity",
            "armax",
            {**base, "actuator": "energy", "fit_method": "lstsq"},
        ),
        StudyModel(
            "armax_valve_lstsq",
            "valve, no positivity",
            "armax",
            {**base, "actuator": "valve", "fit_method": "lstsq"},
        ),
        StudyModel(
            "armax_valve_supply_lstsq",
            "valve x (supply - room), no positivity",
            "armax",
            {**base, "actuator": "valve_supply", "fit_method": "lstsq"},
        ),
        StudyModel(
            "armax",
            "energy, positive (NNLS)",
            "armax",
            {**base, "actuator": "energy", "fit_method": "nnls"},
        ),
        StudyModel(
            "armax_stable",
            "energy, positive + stable",
            "armax",
            {**base, "actuator": "energy", "fit_method": "nnls", "stable": True},
        ),
        StudyModel(
            "armax_lasso",
            "energy, positive Lasso",
            "armax",
            {**base, "actuator": "energy", "fit_method": "lasso"},
        ),
    ]
