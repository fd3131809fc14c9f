"""Named parameter sets (presets) of the wheel-rail model, loaded from TOML.

A preset is an immutable :class:`WheelRailParameters`. Units are in the field names.
The shipped presets are TOML files next to this module:

* ``dong-cao-2022`` – the paper's printed values, verbatim, with every open assumption named;
* ``dong-cao-2022-calibrated`` – the default: free parameters fitted to the paper's Hopf
  points and frequency band (``fleetwear calibrate``; see ``docs/model.md``).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from ..errors import UserInputError, read_toml_file
from ..physics.modal import modal_damping, modal_stiffness

PRESET_DIR = Path(__file__).parent
DEFAULT_PRESET = "dong-cao-2022-calibrated"

ZDOT_STIFFNESS_CHOICES = ("sigma0", "sigma3")
WEAR_LAW_CHOICES = ("force", "work")
"""``wear_law``: eq. 2 of Dong & Cao (2022), ``Δr ∝ |Fτ|``, or the frictional work of their
eq. 1, ``Δr ∝ |Fτ Vr| / Vb`` (:mod:`fleetwear.physics.wear`)."""


PHYSICAL_RANGES: dict[str, tuple[float, float, str]] = {
    "modal_mass_kg": (0.0, 1e4, "a whole wheelset weighs some 2 t"),
    "natural_frequency_hz": (0.0, 2e4, "the audible range; polygon modes lie below 2 kHz"),
    "damping_ratio_default": (0.0, 0.999, "a damping ratio below 1"),
    "sigma0_n_per_m": (0.0, 1e14, "the bristles are no stiffer than the steel's contact"),
    "sigma1_n_s_per_m": (0.0, 1e12, "bristle damping"),
    "sigma2_n_s_per_m": (0.0, 1e12, "viscous friction"),
    "sigma3_n_per_m": (0.0, 1e14, "the bristles are no stiffer than the steel's contact"),
    "stribeck_speed_m_s": (0.0, 100.0, "a sliding speed"),
    "stribeck_exponent": (0.0, 10.0, "the Stribeck curve's shape"),
    "mu_static": (0.0, 2.0, "friction coefficients of steel on steel stay below 1"),
    "mu_sliding": (0.0, 2.0, "friction coefficients of steel on steel stay below 1"),
    "slip_ratio": (0.0, 1.0, "Vb / V = sin psi"),
    "friction_load_factor": (0.0, 1.0, "sin psi"),
    "wheel_load_n_default": (1e3, 5e5, "a static wheel load of 1-500 kN, as a study's load_kn"),
    "diameter_m_default": (0.6, 1.3, "a wheel diameter of 600-1300 mm"),
    "beta_reference_speed_kmh": (1.0, 600.0, "a train speed of 1-600 km/h"),
    "dynamic_load_coefficient_default": (0.0, 0.999, "kd below 1, as a study's kd"),
    "dynamic_load_ratio_default": (0.0, 256.0, "load cycles per revolution up to the profile grid's Nyquist order"),
    "wear_coefficient_kg_per_n_m": (0.0, 1e-6, "a million times the calibrated wear"),
    "wear_density_kg_per_m3": (0.0, 25000.0, "no metal is denser than osmium (22,590 kg/m^3)"),
    "wear_band_width_m": (0.0, 0.2, "the tread is some 0.14 m wide"),
    "unsprung_mass_kg": (0.0, 1e4, "a whole wheelset weighs some 2 t"),
    "rail_bending_stiffness_n_m2": (0.0, 1e9, "a 60 kg/m rail has EI = 6.6e6 N m^2"),
    "rail_mass_kg_per_m": (0.0, 200.0, "the heaviest rails weigh 77 kg/m"),
    "pad_stiffness_n_per_m": (0.0, 1e11, "rail pads are softer than the steel's contact"),
    "pad_damping_n_s_per_m": (0.0, 1e9, "rail pad damping"),
    "support_spacing_m": (0.0, 5.0, "sleepers lie 0.6-0.7 m apart"),
    "rail_head_radius_m": (0.0, 100.0, "a rail head's crown radius, 0.3 m"),
    "youngs_modulus_pa": (0.0, 1.5e12, "diamond's is 1.2e12 Pa"),
    "poisson_ratio": (0.0, 0.4999, "below 0.5"),
    "contact_stiffness_n_per_m": (0.0, 1e12, "a wheel-rail contact's is some 1e9 N/m"),
}
"""The physical range of every numeric field (low, high, why), checked when a preset is made
(a file, ``physics.overrides``, ``calibrate``'s bounds): a value beyond it is a slip of units,
and it would fail late in the dynamics (``docs/reliability.md``, "Bad inputs tried")."""


@dataclass(frozen=True)
class WheelRailParameters:
    """Parameters of the lateral self-excited wheel model (Dong & Cao 2022, Sections 3-4).

    Per-wheel operating values (speed, load, damping ratio, kd, nd, diameter) are given to
    the functions separately; the fields named ``*_default`` here are only their defaults.
    """

    name: str
    source: str
    # wheel mode (Section 4.1)
    modal_mass_kg: float
    natural_frequency_hz: float
    damping_ratio_default: float
    # LuGre (eq. 13)
    sigma0_n_per_m: float
    sigma1_n_s_per_m: float
    sigma2_n_s_per_m: float
    sigma3_n_per_m: float
    zdot_stiffness: str  # "sigma0" or "sigma3": which σ multiplies |Vr| z / g in ż
    stribeck_speed_m_s: float
    stribeck_exponent: float
    mu_static: float
    mu_sliding: float
    slip_ratio: float  # Vb / V = sin ψ in eq. 6 [-]
    friction_load_factor: float  # sin ψ in Fm = μm Fz sin ψ [-]
    # operation (Section 4)
    wheel_load_n_default: float = 80e3
    diameter_m_default: float = 0.920
    beta_reference_speed_kmh: float = 180.0  # β = V / this (see docs/model.md)
    dynamic_load_coefficient_default: float = 0.0  # kd, eq. 15
    dynamic_load_ratio_default: float = 1.0  # nd, eq. 15
    # wear (eqs. 1-3); Kw calibrated to field mean wear (docs/wear.md)
    wear_coefficient_kg_per_n_m: float = 0.0  # Kw of eq. 2 [kg/(N·m)]
    wear_density_kg_per_m3: float = 7800.0
    wear_band_width_m: float = 0.02
    wear_law: str = "force"  # see WEAR_LAW_CHOICES
    # vertical wheel-rail dynamics (fleetwear's, not the paper's: physics.vertical, docs/model.md);
    # CRH3-class wheelset on CRTS slab track (Shock Vib. 2020, 6878252, Table 2) unless noted
    unsprung_mass_kg: float = 940.5  # half of a 1881 kg wheelset [kg]
    rail_bending_stiffness_n_m2: float = 6.624e6  # CHN60: E 2.059e11 Pa x I 3.217e-5 m^4 [N m^2]
    rail_mass_kg_per_m: float = 60.88  # CHN60: 7860 kg/m^3 x 7.745e-3 m^2 [kg/m]
    pad_stiffness_n_per_m: float = 40e6  # rail pad (fastener), vertical [N/m]
    pad_damping_n_s_per_m: float = 52e3  # rail pad, vertical [N s/m]
    support_spacing_m: float = 0.63  # fastener spacing [m]
    rail_head_radius_m: float = 0.3  # CHN60 rail-head crown radius R300 (GB/T 2585) [m]
    youngs_modulus_pa: float = 2.059e11  # wheel and rail steel [Pa]
    poisson_ratio: float = 0.3  # wheel and rail steel [-]
    contact_stiffness_n_per_m: float = 0.0  # 0: the linearised Hertz stiffness at P0; > 0 overrides it [N/m]
    assumptions: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self):
        if self.zdot_stiffness not in ZDOT_STIFFNESS_CHOICES:
            raise UserInputError(f"preset {self.name!r}: zdot_stiffness", self.zdot_stiffness,
                                 f"one of {', '.join(ZDOT_STIFFNESS_CHOICES)}")
        if self.wear_law not in WEAR_LAW_CHOICES:
            raise UserInputError(f"preset {self.name!r}: wear_law", self.wear_law,
                                 f"one of {', '.join(WEAR_LAW_CHOICES)}")
        positive = {"modal_mass_kg", "natural_frequency_hz", "sigma0_n_per_m",
                    "stribeck_speed_m_s", "stribeck_exponent", "slip_ratio",
                    "friction_load_factor", "wheel_load_n_default", "diameter_m_default",
                    "beta_reference_speed_kmh", "unsprung_mass_kg", "rail_bending_stiffness_n_m2", "wear_band_width_m",
                    "rail_mass_kg_per_m", "support_spacing_m", "rail_head_radius_m",
                    "youngs_modulus_pa"}
        for f in fields(self):
            if f.type not in ("float", float):
                continue
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise UserInputError(f"preset {self.name!r}: {f.name}", v, "a finite number")
            if f.name in positive and v <= 0:
                raise UserInputError(f"preset {self.name!r}: {f.name}", v, "a number > 0")
            if v < 0:
                raise UserInputError(f"preset {self.name!r}: {f.name}", v, "a number >= 0")
        if not self.poisson_ratio < 0.5:
            raise UserInputError(f"preset {self.name!r}: poisson_ratio", self.poisson_ratio, "a number in [0, 0.5)")
        for name, (lo, hi, why) in PHYSICAL_RANGES.items():
            v = getattr(self, name)
            if not lo <= v <= hi:
                raise UserInputError(f"preset {self.name!r}: {name}", v, f"a number in [{lo:g}, {hi:g}] ({why})")

    # -- derived quantities -------------------------------------------------------------
    @property
    def modal_stiffness_n_per_m(self) -> float:
        """ks = m (2π fn)² (eq. 20) [N/m]."""
        return float(modal_stiffness(self.modal_mass_kg, self.natural_frequency_hz))

    @property
    def bristle_stiffness_zdot_n_per_m(self) -> float:
        """The σ that enters ż (σ0 or σ3, see ``zdot_stiffness``) [N/m]."""
        return self.sigma0_n_per_m if self.zdot_stiffness == "sigma0" else self.sigma3_n_per_m

    def contact_stiffness(self, load_n, diameter_m):
        """Vertical contact stiffness k_H [N/m]: ``contact_stiffness_n_per_m`` if > 0, else the
        linearised Hertz stiffness at ``load_n`` [N] (:func:`fleetwear.physics.vertical.hertz_stiffness`)."""
        if self.contact_stiffness_n_per_m > 0:
            return np.broadcast_to(float(self.contact_stiffness_n_per_m), np.broadcast(load_n, diameter_m).shape)
        from ..physics.vertical import hertz_stiffness
        return hertz_stiffness(load_n, 0.5 * np.asarray(diameter_m, dtype=float), self.rail_head_radius_m,
                               self.youngs_modulus_pa, self.poisson_ratio)

    def modal_damping_n_s_per_m(self, damping_ratio):
        """cs = 2 ξ sqrt(ks m) (eq. 20) [N·s/m]."""
        return modal_damping(self.modal_mass_kg, self.natural_frequency_hz, damping_ratio)

    def speed_kmh_from_beta(self, beta):
        """V [km/h] from the speed ratio β = V / V_ref."""
        return np.asarray(beta, dtype=float) * self.beta_reference_speed_kmh

    def beta_from_speed_kmh(self, speed_kmh):
        """β [-] from V [km/h]."""
        return np.asarray(speed_kmh, dtype=float) / self.beta_reference_speed_kmh

    def replace(self, **changes) -> "WheelRailParameters":
        """A copy with some fields changed (presets are immutable)."""
        return dataclasses.replace(self, **changes)

    # -- TOML ---------------------------------------------------------------------------
    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["assumptions"] = list(self.assumptions)
        return d

    @classmethod
    def from_dict(cls, data: dict, where: str = "preset") -> "WheelRailParameters":
        known = {f.name: f for f in fields(cls)}
        unknown = sorted(set(data) - set(known))
        if unknown:
            import difflib
            hint = difflib.get_close_matches(unknown[0], known, n=1)
            raise UserInputError(f"{where}: {unknown[0]}", data[unknown[0]],
                                 "a known preset field" + (f" (did you mean {hint[0]!r}?)" if hint else ""))
        missing = [n for n, f in known.items()
                   if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
                   and n not in data]
        if missing:
            raise UserInputError(f"{where}: {missing[0]}", None, "a value (the key is required)")
        kwargs = {}
        for name, value in data.items():
            ftype = known[name].type
            if name == "assumptions":
                value = tuple(str(v) for v in value)
            elif ftype in ("float", float):
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise UserInputError(f"{where}: {name}", value, "a number")
                value = float(value)
            elif not isinstance(value, str):
                raise UserInputError(f"{where}: {name}", value, "a string")
            kwargs[name] = value
        return cls(**kwargs)

    def to_toml(self) -> str:
        return dump_toml(self.to_dict())

    def save(self, path) -> None:
        Path(path).write_text(self.to_toml())


def dump_toml(data: dict) -> str:
    """Serialise a dict of str/float/int/bool values and lists of them to TOML; a dict value
    is a table (``[a.b]``), written after the plain keys of its parent."""
    lines: list[str] = []
    _dump_table(data, (), lines)
    return "\n".join(lines) + "\n"


def _dump_table(data: dict, path: tuple, lines: list) -> None:
    tables = []
    for key, value in data.items():
        if isinstance(value, dict):
            tables.append((key, value))
        else:
            lines.append(f"{_toml_key(key)} = {_toml_value(value)}")
    for key, value in tables:
        sub = (*path, key)
        if lines:
            lines.append("")
        lines.append("[" + ".".join(_toml_key(k) for k in sub) + "]")
        _dump_table(value, sub, lines)


def _toml_key(key: str) -> str:
    """A bare key if it may be one, else a quoted key."""
    return key if key and all(c.isascii() and (c.isalnum() or c in "_-") for c in key) else _toml_string(key)


_TOML_ESCAPES = {"\\": "\\\\", '"': '\\"', "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r"}


def _toml_string(value: str) -> str:
    """A TOML basic string (control characters escaped)."""
    return '"' + "".join(_TOML_ESCAPES.get(c) or (f"\\u{ord(c):04x}" if ord(c) < 0x20 or ord(c) == 0x7f else c)
                         for c in value) + '"'


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(float(value)) if isinstance(value, float) else str(value)
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, (list, tuple)):
        if not value:
            return "[]"
        return "[\n" + "".join(f"  {_toml_value(v)},\n" for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def available_presets() -> dict[str, Path]:
    """Names of the shipped presets and their files."""
    return {p.stem: p for p in sorted(PRESET_DIR.glob("*.toml"))}


def load_preset_file(path) -> WheelRailParameters:
    """Load a preset from a TOML file (a user file or a shipped one)."""
    path = Path(path)
    data = read_toml_file(path, "preset file")
    return WheelRailParameters.from_dict(data, where=f"preset {path.name}")


def resolve_preset(name_or_path, base_dir=None, where: str = "preset",
                   suggest: bool = False) -> Path:
    """The file of a preset: a shipped preset by name, or a ``.toml`` file by path (relative
    to ``base_dir``, default the working directory). Otherwise a :class:`UserInputError`
    naming ``where``, with a did-you-mean suggestion of a shipped name when ``suggest``."""
    presets = available_presets()
    if name_or_path in presets:
        return presets[name_or_path]
    path = Path(name_or_path) if base_dir is None else Path(base_dir) / name_or_path
    if str(name_or_path).endswith(".toml") and path.is_file():
        return path
    import difflib
    hint = difflib.get_close_matches(str(name_or_path), presets, n=1) if suggest else []
    raise UserInputError(where, name_or_path,
                         f"one of {', '.join(presets)} or a path to a preset .toml file"
                         + (f" (did you mean {hint[0]!r}?)" if hint else ""))


def load_preset(name_or_path: str = DEFAULT_PRESET) -> WheelRailParameters:
    """A shipped preset by name, or a preset TOML file by path."""
    return load_preset_file(resolve_preset(name_or_path))
