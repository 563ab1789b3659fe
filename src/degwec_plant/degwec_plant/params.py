"""Model parameters of the DEG-WEC flap: a frozen, validated dataclass loaded from YAML.

Public API
----------
ModelParams
    All constants of the paper's eq. (1) and of the cost functions (3) and (4).
load_params(path=None)
    Read a parameter YAML file (default: the file shipped with this package).
params_from_mapping(data)
    Build and validate :class:`ModelParams` from an already parsed mapping.
ParameterError
    Raised for any invalid value; the message names the key, the value and what is expected.

Units follow the public example: u = v^2 in kV^2, energies in MJ, damage dimensionless.
State order everywhere in this project: ``x = [theta, delta, z1, z2, z3]`` (the paper's).
"""

from __future__ import annotations

import dataclasses
import math
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

__all__ = [
    "ModelParams",
    "ParameterError",
    "load_params",
    "params_from_mapping",
    "default_params",
    "N_STATE",
    "N_RADIATION",
    "STATE_NAMES",
]

N_RADIATION = 3
N_STATE = 2 + N_RADIATION
STATE_NAMES = ("theta", "delta", "z1", "z2", "z3")

#: Upper limit on the size of a parameter file we are willing to parse [bytes].
MAX_PARAM_FILE_BYTES = 1_000_000


class ParameterError(ValueError):
    """An invalid model parameter; the message names key, value and expectation."""


@dataclasses.dataclass(frozen=True, eq=False)
class ModelParams:
    """Constants of the flap model and of the two cost functions.

    Arrays are read-only copies so that the dataclass is effectively immutable.
    """

    inertia: float
    """I_h, flap inertia including added mass at infinite frequency [kg m^2]."""
    stiffness: float
    """K_h, hydrostatic stiffness [N m / rad]."""
    damping: float
    """B_h, linear hydrodynamic/viscous damping [N m s / rad]."""
    radiation_C: np.ndarray
    """C_r (3,), radiation force output row [N m]."""
    radiation_B: np.ndarray
    """B_r (3,), radiation input column."""
    radiation_A: np.ndarray
    """A_r (3, 3), radiation state matrix [1/s]."""
    radiation_S: np.ndarray
    """S_r (3, 3): ``z' S_r z`` is the radiated power [W]."""
    radiation_Q: np.ndarray
    """Q_r (3, 3): ``0.5 z' Q_r z`` is the energy stored in the radiation states [J]."""
    capacitance_C0: float
    """C0, DEG capacitance coefficient; PTO torque ``-C0 theta v^2`` [N m] with v in V."""
    leakage_R0: float
    """R0, DEG leakage resistance; loss ``u / R0`` [MW] with u in kV^2."""
    u_max: float
    """(E_bd h_l)^2, upper input bound [kV^2]."""
    u_damage: float
    """(E_th h_l)^2, damage threshold [kV^2]."""
    theta_max: float
    """Validity bound of the small-angle model [rad] (reported, not enforced)."""
    energy_scale: float = 1e-6
    """Factor from mechanical power [W] to the unit of J1's integrand [MW]."""
    damage_scale: float = 1e-6
    """Normalisation alpha of the damage integrand (eq. (4))."""
    damage_exponent: float = 2.0
    """Exponent p of ``max(u - u_damage, 0)^p``; 2 in the public example, 1 in eq. (4)."""
    gamma_omega: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    """Angular frequencies of the excitation-coefficient table [rad/s]."""
    gamma_values: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    """Excitation coefficient Gamma_F at ``gamma_omega`` [N m / m]."""
    initial_state: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(N_STATE))
    """Default initial state ``[theta, delta, z1, z2, z3]``."""

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, np.ndarray):
                frozen = np.array(value, dtype=float, copy=True)
                frozen.setflags(write=False)
                object.__setattr__(self, field.name, frozen)
        _validate(self)

    @property
    def torque_gain(self) -> float:
        """C0 in N m per (rad kV^2): PTO torque is ``-torque_gain * theta * u``."""
        return self.capacitance_C0 * 1e6

    def replace(self, **changes: Any) -> ModelParams:
        """Return a validated copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict[str, Any]:
        """Plain-Python representation (lists instead of arrays), e.g. for JSON."""
        out: dict[str, Any] = {}
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            out[field.name] = value.tolist() if isinstance(value, np.ndarray) else value
        return out


def _expect_positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ParameterError(f"{name} = {value!r}: expected a finite number > 0")


def _expect_finite_array(name: str, value: np.ndarray, shape: tuple[int, ...]) -> None:
    if value.shape != shape:
        raise ParameterError(f"{name} has shape {value.shape}: expected shape {shape}")
    if not np.all(np.isfinite(value)):
        raise ParameterError(f"{name} = {value.tolist()!r}: expected finite values only")


def _validate(p: ModelParams) -> None:
    for name in ("inertia", "stiffness", "capacitance_C0", "leakage_R0", "u_max", "u_damage",
                 "theta_max", "energy_scale", "damage_scale", "damage_exponent"):
        _expect_positive(name, getattr(p, name))
    if not (math.isfinite(p.damping) and p.damping >= 0):
        raise ParameterError(f"damping = {p.damping!r}: expected a finite number >= 0")
    if p.u_max < p.u_damage:
        raise ParameterError(
            f"u_max = {p.u_max!r}: expected u_max >= u_damage ({p.u_damage!r}); the breakdown "
            "bound cannot lie below the damage threshold")
    if p.damage_exponent < 1:
        raise ParameterError(
            f"damage_exponent = {p.damage_exponent!r}: expected >= 1 (1 = paper eq. (4), "
            "2 = public example)")
    _expect_finite_array("radiation_C", p.radiation_C, (N_RADIATION,))
    _expect_finite_array("radiation_B", p.radiation_B, (N_RADIATION,))
    for name in ("radiation_A", "radiation_S", "radiation_Q"):
        _expect_finite_array(name, getattr(p, name), (N_RADIATION, N_RADIATION))
    _expect_finite_array("initial_state", p.initial_state, (N_STATE,))
    if p.gamma_omega.ndim != 1 or p.gamma_omega.shape != p.gamma_values.shape:
        raise ParameterError(
            f"excitation_coefficient: omega_rad_s has shape {p.gamma_omega.shape} and "
            f"gamma_Nm_per_m has shape {p.gamma_values.shape}: expected two 1-D lists of the "
            "same length")
    if p.gamma_omega.size < 2:
        raise ParameterError(
            f"excitation_coefficient.omega_rad_s has {p.gamma_omega.size} entries: expected "
            "at least 2")
    _expect_finite_array("excitation_coefficient.omega_rad_s", p.gamma_omega,
                         p.gamma_omega.shape)
    _expect_finite_array("excitation_coefficient.gamma_Nm_per_m", p.gamma_values,
                         p.gamma_values.shape)
    if np.any(np.diff(p.gamma_omega) <= 0):
        bad = int(np.argmax(np.diff(p.gamma_omega) <= 0)) + 1
        raise ParameterError(
            f"excitation_coefficient.omega_rad_s[{bad}] = {p.gamma_omega[bad]!r}: expected "
            "strictly increasing frequencies")


# Mapping from YAML keys (section, key) to dataclass fields.
_SCALARS = {
    ("model", "inertia_kgm2"): "inertia",
    ("model", "stiffness_Nm_per_rad"): "stiffness",
    ("model", "damping_Nms_per_rad"): "damping",
    ("model", "deg_capacitance_C0"): "capacitance_C0",
    ("model", "deg_leakage_R0"): "leakage_R0",
    ("model", "u_max_kV2"): "u_max",
    ("model", "u_damage_kV2"): "u_damage",
    ("model", "theta_max_rad"): "theta_max",
    ("costs", "energy_scale"): "energy_scale",
    ("costs", "damage_scale"): "damage_scale",
    ("costs", "damage_exponent"): "damage_exponent",
}
_ARRAYS = {
    ("model", "radiation_C"): ("radiation_C", (N_RADIATION,)),
    ("model", "radiation_B"): ("radiation_B", (N_RADIATION,)),
    ("model", "radiation_A"): ("radiation_A", (N_RADIATION, N_RADIATION)),
    ("model", "radiation_S"): ("radiation_S", (N_RADIATION, N_RADIATION)),
    ("model", "radiation_Q"): ("radiation_Q", (N_RADIATION, N_RADIATION)),
    ("excitation_coefficient", "omega_rad_s"): ("gamma_omega", None),
    ("excitation_coefficient", "gamma_Nm_per_m"): ("gamma_values", None),
}
_INITIAL = ("theta_rad", "delta_rad_s", "z")
_SECTIONS = {"model", "costs", "excitation_coefficient", "initial_state"}


def _number(key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"{key} = {value!r}: expected a number")
    if not math.isfinite(float(value)):
        raise ParameterError(f"{key} = {value!r}: expected a finite number")
    return float(value)


def _array(key: str, value: Any, shape: tuple[int, ...] | None) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{key} = {value!r}: expected a (nested) list of numbers") from None
    if shape is not None:
        if arr.size != int(np.prod(shape)) or (arr.ndim > 1 and arr.shape != shape
                                                and arr.squeeze().shape != shape):
            raise ParameterError(f"{key} has shape {arr.shape}: expected shape {shape}")
        arr = arr.reshape(shape)
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{key} = {arr.tolist()!r}: expected finite values only")
    return arr


def params_from_mapping(data: Mapping[str, Any]) -> ModelParams:
    """Validate a parsed parameter document and return :class:`ModelParams`.

    Unknown sections or keys are refused so that a typo never silently falls back to a
    default.
    """
    if not isinstance(data, Mapping):
        raise ParameterError(f"parameter document is {type(data).__name__}: expected a mapping")
    unknown = set(data) - _SECTIONS
    if unknown:
        raise ParameterError(f"unknown section(s) {sorted(unknown)}: expected {sorted(_SECTIONS)}")
    known_keys = {key for key in list(_SCALARS) + list(_ARRAYS)}
    kwargs: dict[str, Any] = {}
    for section in ("model", "costs", "excitation_coefficient"):
        content = data.get(section, {}) or {}
        if not isinstance(content, Mapping):
            raise ParameterError(f"{section} = {content!r}: expected a mapping")
        for key in content:
            if (section, key) not in known_keys:
                raise ParameterError(f"unknown key {section}.{key}")
    for (section, key), field in _SCALARS.items():
        content = data.get(section) or {}
        if key in content:
            kwargs[field] = _number(f"{section}.{key}", content[key])
        elif section == "model":
            raise ParameterError(f"missing key {section}.{key}")
    for (section, key), (field, shape) in _ARRAYS.items():
        content = data.get(section) or {}
        if key not in content:
            raise ParameterError(f"missing key {section}.{key}")
        kwargs[field] = _array(f"{section}.{key}", content[key], shape)
    init = data.get("initial_state")
    if init is not None:
        if not isinstance(init, Mapping) or set(init) != set(_INITIAL):
            raise ParameterError(
                f"initial_state = {init!r}: expected a mapping with keys {list(_INITIAL)}")
        z = _array("initial_state.z", init["z"], (N_RADIATION,))
        kwargs["initial_state"] = np.concatenate([
            [_number("initial_state.theta_rad", init["theta_rad"]),
             _number("initial_state.delta_rad_s", init["delta_rad_s"])], z])
    else:
        kwargs["initial_state"] = np.zeros(N_STATE)
    return ModelParams(**kwargs)


#: libyaml's safe loader where PyYAML has it (the pure-Python one takes ~0.1 s of every
#: node's start-up for the packaged file), else the pure-Python one; both build the same data.
_SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def load_params(path: str | Path | None = None) -> ModelParams:
    """Load model parameters from a YAML file (default: the one shipped with the package)."""
    if path is None:
        text = resources.files("degwec_plant").joinpath("data/degwec_params.yaml").read_text()
        origin = "packaged degwec_params.yaml"
    else:
        path = Path(path)
        if not path.is_file():
            raise ParameterError(f"parameter file {str(path)!r} does not exist")
        if path.stat().st_size > MAX_PARAM_FILE_BYTES:
            raise ParameterError(
                f"parameter file {str(path)!r} is {path.stat().st_size} bytes: expected at most "
                f"{MAX_PARAM_FILE_BYTES}")
        text = path.read_text()
        origin = str(path)
    try:
        data = yaml.load(text, Loader=_SAFE_LOADER)  # noqa: S506 - a safe loader
    except yaml.YAMLError as exc:
        raise ParameterError(f"{origin}: malformed YAML: {exc}") from None
    try:
        return params_from_mapping(data)
    except ParameterError as exc:
        raise ParameterError(f"{origin}: {exc}") from None


_DEFAULT: ModelParams | None = None


def default_params() -> ModelParams:
    """The packaged parameters, loaded once per process."""
    global _DEFAULT
    if _DEFAULT is None:
        _DEFAULT = load_params()
    return _DEFAULT
