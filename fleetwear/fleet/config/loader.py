"""Loading the fleet config: a TOML file, checked completely when it is loaded.

:func:`load_config` reads a fleet file (see ``docs/config.md`` for every key) and returns
an immutable :class:`~fleetwear.fleet.config.schema.FleetConfig`. Every problem raises
:class:`UserInputError` whose ``where`` is the full key path. Every default comes from
:data:`~fleetwear.fleet.config.defaults.DEFAULTS` through :func:`_get` / :func:`_default`, which
record in ``used`` the defaults that are assumptions (``FleetConfig.assumed_defaults_used``).

A file written by :meth:`FleetConfig.to_toml_dict` has a ``[resolved]`` table; in it
``physics.parameters`` is the complete parameter set (``physics.overrides`` already
applied, recorded only), shares are taken as written (not normalised again), and
``assumed_defaults_used`` and ``overrides`` are those of the config it was written from.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
from pathlib import Path

from ...errors import UserInputError
from ...presets import WheelRailParameters, dump_toml, load_preset_file, resolve_preset
from ...taichi_runtime import MAX_THREADS
from ...growth.trajectories import SPEED_SCATTER_LIMIT_SD
from .checks import (as_bool, as_list, as_string, as_table, calendar_date, check_keys, integer, nonnegative,
                     number, positive, quoted_key, run_end, run_steps, share_fractions, wheel_diameter)
from .defaults import (ASSUMED_DEFAULTS, DEFAULTS, LEVEL_RANGE_DB, MAX_AUDIT_WHEELS, MAX_CARS_PER_TRAINSET,
                       MAX_DAILY_KM, MAX_HORIZON_KM, MAX_LOAD_KN, MAX_ORDER, MAX_RESIDUAL_ROUGHNESS_UM, MAX_SEED,
                       MAX_SPEED_KMH, MAX_STEPS, MAX_WHEELS, MAX_WHEELS_PER_CAR, MAX_WINDOW_REVOLUTIONS,
                       MIN_LOAD_KN, MIN_SPEED_KMH, OVERRIDE_KEYS, SHARE_TOLERANCE)
from .distributions import Distribution, parse_distribution
from .schema import (FleetConfig, FleetSection, MaintenanceSection, OperationSection, PhysicsSection,
                     RouteConfig, RunSection)


def load_config(path) -> FleetConfig:
    """Read and check a fleet TOML file.

    Raises
    ------
    UserInputError
        For a missing file, invalid TOML, or any bad key or value; ``where`` is the
        full key path (``fleet.load_n.sd``, ``operation.routes.<name>.shares``, ...).
    """
    path = Path(path)
    if not path.is_file():
        raise UserInputError("config file", str(path), "an existing fleet TOML file")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise UserInputError(f"config file {path.name}", str(exc), "a readable UTF-8 file") from None
    return parse_config(text, name=path.stem, base_dir=path.parent, source=str(path))


def _run_name(name: str) -> str:
    """``name`` if it is one path part (it names the run directory under ``reports/``)."""
    if name in (".", "..") or any(c in name for c in "/\\\0") or name != name.strip() or name.startswith("."):
        raise UserInputError("name", name, "one path part (letters, digits, '-', '_', '.'; no "
                             "'/', no leading '.'): it names the run directory under reports/")
    return name


def config_from_dict(data: dict, name: str = "fleet", base_dir=None, source: str = "<dict>") -> FleetConfig:
    """Check a fleet file given as a dict of TOML values, e.g. :meth:`FleetConfig.to_toml_dict`:
    ``parse_config(dump_toml(data), ...)``, so ``toml_text`` is the file the dict makes."""
    return parse_config(dump_toml(data), name=name, base_dir=base_dir, source=source)


def parse_config(text: str, name: str = "fleet", base_dir=None, source: str = "<string>") -> FleetConfig:
    """Check fleet TOML ``text``; ``name`` is the default of the ``name`` key and
    ``base_dir`` resolves a relative ``physics.preset`` path (default: the working directory).
    Its errors are marked ``in_config``: their ``where`` is a key of the file, never a CLI flag."""
    try:
        return _parse_config(text, name, base_dir, source)
    except UserInputError as exc:
        exc.in_config = True                   # `name` is the file's key, not calibrate's --name
        raise


def _parse_config(text: str, name: str, base_dir, source: str) -> FleetConfig:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UserInputError(f"config {source}", str(exc), "valid TOML") from None
    used: list[str] = []
    # [resolved] is written by FleetConfig.to_toml_dict, not by hand: not offered in the key list
    resolved = as_table("resolved", data["resolved"]) if "resolved" in data else None
    check_keys("", {k: v for k, v in data.items() if k != "resolved"},
               ("name", "description", "fleet", "operation", "maintenance", "physics", "run",
                "assumptions"), "the top level")
    cfg_name = _run_name(as_string("name", _get(data, "name", used, name=name), nonempty=True))
    description = as_string("description", _get(data, "description", used))
    normalise = resolved is None
    physics = _parse_physics(as_table("physics", data.get("physics", {})),
                             Path(base_dir) if base_dir is not None else Path.cwd(), used,
                             embedded=resolved is not None)
    fleet = _parse_fleet(as_table("fleet", data.get("fleet", {})), physics.parameters, used, normalise)
    operation = _parse_operation(as_table("operation", data.get("operation", {})), used, normalise)
    maintenance = _parse_maintenance(as_table("maintenance", data.get("maintenance", {})), fleet, used,
                                     normalise)
    run = _parse_run(as_table("run", data.get("run", {})), operation, maintenance, used)
    length = physics.tables.length_km          # a table's steps are run.step_km long
    run_steps("physics.tables.length_km", length, length, run.step_km)
    raw_assumptions = as_table("assumptions", data.get("assumptions", {}))
    assumptions = tuple((k, as_string(f"assumptions.{quoted_key(k)}", v)) for k, v in raw_assumptions.items())
    overrides: tuple = ()
    if resolved is not None:
        before, overrides = _parse_resolved(resolved)
        used = [*before, *(k for k in used if k not in before)]
    return FleetConfig(name=cfg_name, description=description, fleet=fleet, operation=operation,
                       maintenance=maintenance, physics=physics, run=run, assumptions=assumptions,
                       toml_text=text, source=source, assumed_defaults_used=tuple(used),
                       overrides=overrides)


# -- defaults ----------------------------------------------------------------------------

def _default(key: str, used: list, **context):
    """The default of ``key`` (:data:`DEFAULTS`); an assumed one is recorded in ``used``."""
    d = DEFAULTS[key]
    if d.assumed and key not in used:
        used.append(key)
    return d.resolve(**context)


def _get(t: dict, key: str, used: list, **context):
    """The value of table ``t`` for the last part of ``key``, else the key's default
    (:func:`_default`, computed from ``context`` where it depends on other values)."""
    leaf = key.rsplit(".", 1)[-1]
    return t[leaf] if leaf in t else _default(key, used, **context)


# -- sections ----------------------------------------------------------------------------

def _parse_physics(t: dict, base_dir: Path, used: list, embedded: bool = False) -> PhysicsSection:
    check_keys("physics", t, ("preset", "overrides", "contact_feedback", "growth_model", "tables")
               + (("parameters",) if embedded else ()))
    preset = as_string("physics.preset", _get(t, "physics.preset", used), nonempty=True)
    if "parameters" in t:  # a resolved file: the parameters as run, physics.overrides applied
        try:
            params = WheelRailParameters.from_dict(as_table("physics.parameters", t["parameters"]),
                                                   where="physics.parameters")
        except UserInputError as exc:
            if exc.where == "physics.parameters":
                raise
            fld = exc.where.split(": ", 1)[-1]
            raise UserInputError(f"physics.parameters.{fld}", exc.value, exc.expected) from None
    else:
        file = resolve_preset(preset, base_dir, where="physics.preset", suggest=True)
        try:
            params = load_preset_file(file)
        except UserInputError as exc:
            raise UserInputError(f"physics.preset ({exc.where})", exc.value, exc.expected) from None
    raw = as_table("physics.overrides", _get(t, "physics.overrides", used))
    kinds = {f.name: f.type for f in dataclasses.fields(WheelRailParameters)}
    strings = ("zdot_stiffness", "wear_law")
    settable = sorted(n for n, ty in kinds.items() if ty in ("float", float) or n in strings)
    overrides, changes = [], {}
    for k, v in raw.items():
        where = f"physics.overrides.{quoted_key(k)}"
        if k not in settable:
            hint = difflib.get_close_matches(k, settable, n=1)
            raise UserInputError(where, v, "a numeric preset field (or zdot_stiffness, wear_law)"
                                 + (f" (did you mean {hint[0]!r}?)" if hint else ""))
        v = as_string(where, v) if k in strings else number(where, v)
        changes[k] = v
        overrides.append((k, v))
    if changes and "parameters" not in t:
        notes = tuple(f"{k} = {v!r} set by the fleet config (physics.overrides; preset value "
                      f"{getattr(params, k)!r})" for k, v in overrides)
        try:
            params = params.replace(**changes, assumptions=params.assumptions + notes)
        except UserInputError as exc:
            fld = exc.where.split(": ", 1)[-1]
            raise UserInputError(f"physics.overrides.{fld}", exc.value, exc.expected) from None
    feedback = as_bool("physics.contact_feedback", _get(t, "physics.contact_feedback", used))
    from ...growth.models import GROWTH_MODELS
    model = as_string("physics.growth_model", _get(t, "physics.growth_model", used), nonempty=True)
    if model not in GROWTH_MODELS:
        hint = difflib.get_close_matches(model, GROWTH_MODELS, n=1)
        raise UserInputError("physics.growth_model", model, f"one of {', '.join(GROWTH_MODELS)}"
                             + (f" (did you mean {hint[0]!r}?)" if hint else ""))
    return PhysicsSection(preset=preset, overrides=tuple(overrides), contact_feedback=feedback,
                          parameters=params, growth_model=model, tables=_parse_tables(t.get("tables", {})))


def _parse_tables(raw) -> "TrajectoryGrid":
    """``physics.tables``: the trajectory tables' lattice (:class:`~fleetwear.growth.trajectories.TrajectoryGrid`)."""
    from ...growth.trajectories import TrajectoryGrid
    t = as_table("physics.tables", raw)
    check_keys("physics.tables", t, ("diameter_step_mm", "realizations", "length_km"))
    grid = TrajectoryGrid()
    raw = t.get("diameter_step_mm", grid.diameter_step_mm)
    step = positive("physics.tables.diameter_step_mm", raw, maximum=100.0)
    if step < 0.1:          # a finer step than a lathe sets diameters: a lattice without end
        raise UserInputError("physics.tables.diameter_step_mm", raw, "a spacing in [0.1, 100] mm")
    return TrajectoryGrid(
        diameter_step_mm=step,
        realizations=integer("physics.tables.realizations", t.get("realizations", grid.realizations), 1, 16),
        length_km=positive("physics.tables.length_km", t.get("length_km", grid.length_km), maximum=MAX_HORIZON_KM))


def _parse_fleet(t: dict, params: WheelRailParameters, used: list, normalise: bool = True) -> FleetSection:
    check_keys("fleet", t, ("wheels", "trainsets", "cars_per_trainset", "wheels_per_car",
                            "new_diameter_mm", "scrap_diameter_mm", "initial_diameter_mm",
                            "load_n", "damping_ratio", "car_load_n", "initial_age_km"))
    cars = integer("fleet.cars_per_trainset", _get(t, "fleet.cars_per_trainset", used), 1, MAX_CARS_PER_TRAINSET)
    wpc = integer("fleet.wheels_per_car", _get(t, "fleet.wheels_per_car", used), 1, MAX_WHEELS_PER_CAR)
    per_train = cars * wpc
    if "trainsets" in t:
        trainsets = integer("fleet.trainsets", t["trainsets"], 1, MAX_WHEELS)
        wheels = trainsets * per_train
        if wheels > MAX_WHEELS:
            raise UserInputError("fleet.trainsets", t["trainsets"], f"a fleet of at most {MAX_WHEELS} wheels "
                                 f"(trainsets x cars_per_trainset x wheels_per_car = {wheels})")
        if "wheels" in t and integer("fleet.wheels", t["wheels"], 1, MAX_WHEELS) != wheels:
            raise UserInputError("fleet.wheels", t["wheels"],
                                 f"trainsets x cars_per_trainset x wheels_per_car = {wheels} "
                                 "(or leave out one of fleet.wheels / fleet.trainsets)")
    elif "wheels" in t:
        wheels = integer("fleet.wheels", t["wheels"], 1, MAX_WHEELS)
        trainsets = -(-wheels // per_train)
    else:
        raise UserInputError("fleet.wheels", None,
                             "a number of wheels (or fleet.trainsets, with cars_per_trainset "
                             "and wheels_per_car)")

    new = wheel_diameter("fleet.new_diameter_mm", _get(t, "fleet.new_diameter_mm", used))
    scrap_raw = _get(t, "fleet.scrap_diameter_mm", used)
    scrap = wheel_diameter("fleet.scrap_diameter_mm", scrap_raw)
    if scrap >= new:
        raise UserInputError("fleet.scrap_diameter_mm", scrap_raw,
                             f"a diameter below fleet.new_diameter_mm ({new:g} mm)")

    raw = _get(t, "fleet.initial_diameter_mm", used, scrap=scrap, new=new)
    if raw == "new":
        initial = Distribution.fixed(new)
    else:
        initial = parse_distribution(raw, "fleet.initial_diameter_mm", domain=(scrap, new),
                                     domain_text=f"diameters within [fleet.scrap_diameter_mm, "
                                                 f"fleet.new_diameter_mm] = [{scrap:g}, {new:g}] mm",
                                     also="or the string \"new\"", normalise=normalise)

    min_load_n, max_load_n = MIN_LOAD_KN * 1e3, MAX_LOAD_KN * 1e3
    load = parse_distribution(_get(t, "fleet.load_n", used, params=params), "fleet.load_n",
                              domain=(min_load_n, math.inf),
                              domain_text=f"wheel loads > 0 N, of at least {min_load_n:g} N (a wheel on the rail)",
                              normalise=normalise, at_most=max_load_n,
                              at_most_text="static wheel loads [N], as a study's load_kn (high-speed wheels carry 60-90 kN)")
    car_load = None
    if "car_load_n" in t:
        where = "fleet.car_load_n"
        lst = as_list(where, t["car_load_n"])
        if len(lst) != cars:
            raise UserInputError(where, t["car_load_n"],
                                 f"a list of {cars} loads [N], one per car (fleet.cars_per_trainset)")
        car_load = tuple(positive(f"{where}[{i}]", v, maximum=max_load_n) for i, v in enumerate(lst))
        if min(car_load) < min_load_n:
            raise UserInputError(where, t["car_load_n"], f"loads in [{min_load_n:g}, {max_load_n:g}] N")

    xi0 = params.damping_ratio_default
    if "damping_ratio" not in t and not xi0 > 0:
        raise UserInputError("fleet.damping_ratio", None,
                             f"a distribution (the preset's damping_ratio_default is {xi0!r})")
    damping = parse_distribution(_get(t, "fleet.damping_ratio", used, params=params),
                                 "fleet.damping_ratio", domain=(0.0, 1.0),
                                 domain_text="damping ratios in (0, 1)", open_low=True,
                                 open_high=True, normalise=normalise)
    age = None
    if "initial_age_km" in t:
        age = parse_distribution(t["initial_age_km"], "fleet.initial_age_km", domain=(0.0, MAX_HORIZON_KM),
                                 domain_text=f"distances since reprofiling in [0, {MAX_HORIZON_KM:g}] km",
                                 normalise=normalise)
    return FleetSection(wheels=wheels, trainsets=trainsets, cars_per_trainset=cars,
                        wheels_per_car=wpc, new_diameter_mm=new, scrap_diameter_mm=scrap,
                        initial_diameter_mm=initial, load_n=load, damping_ratio=damping,
                        car_load_n=car_load, initial_age_km=age)


def _parse_operation(t: dict, used: list, normalise: bool = True) -> OperationSection:
    check_keys("operation", t, ("daily_km", "routes", "route_shares", "speed_hold_km"))
    hold_raw = _get(t, "operation.speed_hold_km", used)
    hold = positive("operation.speed_hold_km", hold_raw, maximum=MAX_HORIZON_KM)
    if hold < 1.0:              # the k-th hold of a step: a period index that outgrows 64 bits
        raise UserInputError("operation.speed_hold_km", hold_raw, f"a distance in [1, {MAX_HORIZON_KM:g}] km")
    daily = parse_distribution(_get(t, "operation.daily_km", used), "operation.daily_km",
                               domain=(0.0, math.inf), domain_text="daily mileages > 0 km",
                               open_low=True, normalise=normalise, at_most=MAX_DAILY_KM,
                               at_most_text=f"daily mileages [km]: a day at {MAX_SPEED_KMH:g} km/h")

    routes_t = as_table("operation.routes", t.get("routes", {}))
    if "routes" in t and not routes_t:          # an empty table is a mistake, not a wish for the default
        raise UserInputError("operation.routes", {}, "at least one route ([operation.routes.<name>] with "
                             "speeds_kmh), or no operation.routes for the default route")
    routes_t = routes_t or _default("operation.routes", used)
    routes = []
    for rname, rt in routes_t.items():
        where = f"operation.routes.{quoted_key(rname)}"
        rt = as_table(where, rt)
        check_keys(where, rt, ("speeds_kmh", "shares", "speed_sd_kmh"))
        if "speeds_kmh" not in rt:
            raise UserInputError(f"{where}.speeds_kmh", None, "a list of cruise speeds [km/h]")
        speeds = as_list(f"{where}.speeds_kmh", rt["speeds_kmh"], nonempty=True)
        speeds = tuple(positive(f"{where}.speeds_kmh[{i}]", v, maximum=MAX_SPEED_KMH) for i, v in enumerate(speeds))
        if min(speeds) < MIN_SPEED_KMH:          # the range of a study's speed_kmh
            i = speeds.index(min(speeds))
            raise UserInputError(f"{where}.speeds_kmh[{i}]", speeds[i],
                                 f"a speed in [{MIN_SPEED_KMH:g}, {MAX_SPEED_KMH:g}] km/h")
        if "shares" in rt:
            shares = share_fractions(f"{where}.shares", rt["shares"], len(speeds), "speeds_kmh", normalise)
        elif len(speeds) == 1:
            shares = (1.0,)
        else:
            raise UserInputError(f"{where}.shares", None,
                                 f"a list of {len(speeds)} distance shares, one per speed in speeds_kmh")
        sd_raw = _get(rt, "operation.routes.<route>.speed_sd_kmh", used)
        sd = nonnegative(f"{where}.speed_sd_kmh", sd_raw)
        top = (MAX_SPEED_KMH - max(speeds)) / SPEED_SCATTER_LIMIT_SD   # the draws reach speed + 3 sd
        if sd > top:
            raise UserInputError(f"{where}.speed_sd_kmh", sd_raw, f"a scatter in [0, {top:g}] km/h: the route's "
                                 f"fastest speed {max(speeds):g} km/h + {SPEED_SCATTER_LIMIT_SD:g} sd stays "
                                 f"<= {MAX_SPEED_KMH:g} km/h")
        routes.append(RouteConfig(name=rname, speeds_kmh=speeds, shares=shares, speed_sd_kmh=sd))
    names = [r.name for r in routes]

    if "route_shares" in t:
        where = "operation.route_shares"
        raw = as_table(where, t["route_shares"])
        shares = dict.fromkeys(names, 0.0)
        for k, v in raw.items():
            if k not in shares:
                hint = difflib.get_close_matches(k, names, n=1)
                raise UserInputError(f"{where}.{quoted_key(k)}", v,
                                     f"a route defined under [operation.routes] ({', '.join(names)})"
                                     + (f" (did you mean {hint[0]!r}?)" if hint else ""))
            shares[k] = nonnegative(f"{where}.{quoted_key(k)}", v)
        total = sum(shares.values())
        if abs(total - 1.0) > SHARE_TOLERANCE:
            raise UserInputError(where, raw, f"route shares that sum to 1 (they sum to {total:.6g}; "
                                             f"tolerance {SHARE_TOLERANCE:g})")
        route_shares = tuple(shares[n] / total if normalise else shares[n] for n in names)
    elif len(routes) == 1:
        route_shares = (1.0,)
    else:
        raise UserInputError("operation.route_shares", None,
                             f"a table of route shares (sum 1) over the routes {', '.join(names)}")
    return OperationSection(daily_km=daily, routes=tuple(routes), route_shares=route_shares, speed_hold_km=hold)


def _parse_maintenance(t: dict, fleet: FleetSection, used: list, normalise: bool = True) -> MaintenanceSection:
    check_keys("maintenance", t, ("interval_km", "threshold_db", "threshold_orders",
                                  "cut_margin_mm", "residual_roughness_um",
                                  "replacement_diameter_mm", "watch_level_db", "watch_share"))
    interval = positive("maintenance.interval_km", t["interval_km"], MAX_HORIZON_KM) if "interval_km" in t else None
    threshold = _level_db("maintenance.threshold_db", t["threshold_db"]) if "threshold_db" in t else None
    if interval is None and threshold is None:
        raise UserInputError("maintenance", t,
                             "at least one of maintenance.interval_km (reprofile every so many km) "
                             "or maintenance.threshold_db (reprofile above a polygon level); no "
                             "source gives either, so label the value in [assumptions]")
    where = "maintenance.threshold_orders"
    raw = _get(t, where, used)
    lst = as_list(where, raw)
    if len(lst) != 2:
        raise UserInputError(where, raw, f"two orders [low, high] with 1 <= low <= high <= {MAX_ORDER}")
    lo, hi = (integer(f"{where}[{i}]", v, 1) for i, v in enumerate(lst))
    if not lo <= hi <= MAX_ORDER:
        raise UserInputError(where, raw, f"two orders [low, high] with 1 <= low <= high <= {MAX_ORDER}")
    margin = nonnegative("maintenance.cut_margin_mm", _get(t, "maintenance.cut_margin_mm", used))
    span = 0.5 * (fleet.new_diameter_mm - fleet.scrap_diameter_mm)
    if margin >= span:
        raise UserInputError("maintenance.cut_margin_mm", t.get("cut_margin_mm"),
                             f"a radial margin below half the usable diameter range ({span:g} mm)")
    residual = parse_distribution(_get(t, "maintenance.residual_roughness_um", used),
                                  "maintenance.residual_roughness_um", domain=(0.0, math.inf),
                                  domain_text="amplitudes >= 0 µm", normalise=normalise,
                                  at_most=MAX_RESIDUAL_ROUGHNESS_UM,
                                  at_most_text="residual roughness rms [µm] (40 dB re 1 µm: a reprofiled "
                                               "wheel is well below the 10-20 dB that get it reprofiled)")
    rep_raw = _get(t, "maintenance.replacement_diameter_mm", used, new=fleet.new_diameter_mm)
    rep = wheel_diameter("maintenance.replacement_diameter_mm", rep_raw)
    if not fleet.scrap_diameter_mm < rep <= fleet.new_diameter_mm:
        raise UserInputError("maintenance.replacement_diameter_mm", rep_raw,
                             f"a diameter in ({fleet.scrap_diameter_mm:g}, {fleet.new_diameter_mm:g}] mm "
                             "(above fleet.scrap_diameter_mm, at most fleet.new_diameter_mm)")
    watch = _level_db("maintenance.watch_level_db",
                      _get(t, "maintenance.watch_level_db", used, threshold=threshold))
    share_raw = _get(t, "maintenance.watch_share", used)
    share = number("maintenance.watch_share", share_raw)
    if not 0.0 <= share <= 1.0:
        raise UserInputError("maintenance.watch_share", share_raw,
                             "a share of the wheel-km in [0, 1] (0.05: 5 %)")
    return MaintenanceSection(interval_km=interval, threshold_db=threshold, threshold_orders=(lo, hi),
                              cut_margin_mm=margin, residual_roughness_um=residual,
                              replacement_diameter_mm=rep, watch_level_db=watch, watch_share=share)


def _level_db(where: str, v) -> float:
    """A polygon level in :data:`LEVEL_RANGE_DB` [dB re 1 µm]."""
    x, (lo, hi) = number(where, v), LEVEL_RANGE_DB
    if not lo <= x <= hi:
        raise UserInputError(where, v, f"a level in [{lo:g}, {hi:g}] dB re 1 µm (1 nm to 3 mm)")
    return x


def _parse_run(t: dict, operation: OperationSection, maintenance: MaintenanceSection,
               used: list) -> RunSection:
    check_keys("run", t, ("horizon_km", "horizon_years", "step_km", "window_revolutions",
                          "seed", "threads", "checkpoint_every", "shard_wheels", "start_date", "audit_wheels"))
    years = None
    if "horizon_km" in t and "horizon_years" in t:
        raise UserInputError("run.horizon_years", t["horizon_years"],
                             "either run.horizon_km or run.horizon_years, not both")
    if "horizon_years" in t:
        years = positive("run.horizon_years", t["horizon_years"])
        horizon = years * 365.0 * operation.daily_km.expected_value()
        if horizon > MAX_HORIZON_KM:
            raise UserInputError("run.horizon_years", years, f"a horizon of at most {MAX_HORIZON_KM:g} km "
                                 f"(this is {horizon:g} km)")
    else:
        horizon = positive("run.horizon_km", _get(t, "run.horizon_km", used), maximum=MAX_HORIZON_KM)
    step_raw = _get(t, "run.step_km", used)
    step = positive("run.step_km", step_raw)
    if step > horizon:
        raise UserInputError("run.step_km", step_raw, f"a step <= the horizon ({horizon:g} km)")
    run_steps("run.step_km", step_raw, horizon, step)
    if maintenance.interval_km is not None and step > maintenance.interval_km:
        raise UserInputError("run.step_km", step_raw,
                             f"a step <= maintenance.interval_km ({maintenance.interval_km:g} km), "
                             "so that reprofiling can happen at its interval")
    window = integer("run.window_revolutions", _get(t, "run.window_revolutions", used), 1, MAX_WINDOW_REVOLUTIONS)
    seed = integer("run.seed", _get(t, "run.seed", used), 0, MAX_SEED)
    threads = integer("run.threads", _get(t, "run.threads", used), 1, MAX_THREADS)
    every = integer("run.checkpoint_every", _get(t, "run.checkpoint_every", used), 1, MAX_STEPS)
    shard = integer("run.shard_wheels", t["shard_wheels"], 1, MAX_WHEELS) if "shard_wheels" in t else None
    start = calendar_date("run.start_date", t["start_date"]) if "start_date" in t else None
    if start is not None:
        run_end("run.start_date", t["start_date"], start, horizon, operation.daily_km)
    else:
        run_end("run.horizon_years" if years else "run.horizon_km", years or horizon, None, horizon,
                operation.daily_km)
    audit = integer("run.audit_wheels", t["audit_wheels"], 0, MAX_AUDIT_WHEELS) if "audit_wheels" in t else None
    return RunSection(horizon_km=horizon, horizon_years=years, step_km=step,
                      window_revolutions=window, seed=seed, threads=threads,
                      checkpoint_every=every, shard_wheels=shard, start_date=start, audit_wheels=audit)


def _parse_resolved(t: dict) -> tuple[tuple[str, ...], tuple[tuple[str, object], ...]]:
    """``[resolved]`` of a file written by :meth:`FleetConfig.to_toml_dict`: the assumed
    defaults and the CLI overrides of the config it was written from."""
    check_keys("resolved", t, ("assumed_defaults_used", "overrides"))
    known = [a.key for a in ASSUMED_DEFAULTS]
    where = "resolved.assumed_defaults_used"
    keys = []
    for i, k in enumerate(as_list(where, t.get("assumed_defaults_used", []))):
        k = as_string(f"{where}[{i}]", k)
        if k not in known:
            hint = difflib.get_close_matches(k, known, n=1)
            raise UserInputError(f"{where}[{i}]", k, "a key of ASSUMED_DEFAULTS"
                                 + (f" (did you mean {hint[0]!r}?)" if hint else ""))
        keys.append(k)
    where = "resolved.overrides"
    overrides = []
    for i, pair in enumerate(as_list(where, t.get("overrides", []))):
        w = f"{where}[{i}]"
        if not (isinstance(pair, list) and len(pair) == 2 and pair[0] in OVERRIDE_KEYS):
            raise UserInputError(w, pair, f"a pair [key, value], key one of {', '.join(OVERRIDE_KEYS)}")
        k, v = pair
        overrides.append((k, positive(f"{w}[1]", v, MAX_HORIZON_KM) if k == "run.horizon_km"
                          else integer(f"{w}[1]", v, 0, MAX_SEED)))
    return tuple(keys), tuple(overrides)
