"""One CLI subcommand (:class:`Command`) and the option groups several of them share."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable


@dataclass(frozen=True)
class Command:
    """``fleetwear NAME``: ``add_arguments(parser)`` declares its options (``--json`` is
    added for every command) and ``run(args)`` does it, returning the exit code (None: 0),
    after :func:`no_empty_values`."""

    name: str
    help: str
    add_arguments: Callable
    run: Callable

    def __post_init__(self):
        body = self.run

        def run(args):
            no_empty_values(args)
            return body(args)
        object.__setattr__(self, "run", run)


def no_empty_values(args) -> None:
    """Refuse an option given ``--``, as in ``--trials=--``: argparse drops the ``--`` and gives the
    option an empty list, which no option takes (``nargs="+"`` ones need a value too)."""
    from ..errors import UserInputError
    for dest, value in vars(args).items():
        if isinstance(value, list) and not value:
            raise UserInputError(dest, "--", "a value")


def add_operating(p, speed: bool = True) -> None:
    if speed:
        g = p.add_mutually_exclusive_group()
        g.add_argument("--speed-kmh", type=float, help="train speed V [km/h]")
        g.add_argument("--beta", type=float, help="speed ratio β = V / 180 km/h [-]")
    p.add_argument("--load-kn", type=float, help="static wheel load P0 [kN] (preset default)")
    p.add_argument("--damping-ratio", type=float, help="modal damping ratio ξ [-] (preset default)")


def add_cluster(p, what: str) -> None:
    """``--workers N`` | ``--scheduler ADDR``: run ``what`` on Dask (docs/scale-out.md)."""
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N",
                       help=f"run the {what} on a local Dask cluster of N worker processes")
    where.add_argument("--scheduler", metavar="ADDR",
                       help=f"run the {what} on the Dask cluster at ADDR (tcp://HOST:PORT)")


def add_preset(p, default=None) -> None:
    from ..presets import DEFAULT_PRESET
    p.add_argument("--preset", default=default or DEFAULT_PRESET,
                   help="parameter preset: a name (`fleetwear presets`) or a .toml file")


def add_wear_law(p) -> None:
    from ..presets import WEAR_LAW_CHOICES
    p.add_argument("--wear-law", choices=WEAR_LAW_CHOICES,
                   help="eq. 2's |Fτ| or the frictional work per pass (default: the preset's)")


def add_growth_model(p, help_: str = "closed-loop (the prediction) or coherent-bound (the upper bound)") -> None:
    from ..growth.models import DEFAULT_GROWTH_MODEL, GROWTH_MODELS
    p.add_argument("--growth-model", choices=list(GROWTH_MODELS), default=DEFAULT_GROWTH_MODEL, help=help_)


def add_wheel(p) -> None:
    """One wheel at one operating point (``simulate``, ``evolve``)."""
    add_preset(p)
    p.add_argument("--speed-kmh", type=float, required=True, help="train speed V [km/h]")
    p.add_argument("--diameter-mm", type=float, help="wheel diameter D [mm] (preset default)")
    add_operating(p, speed=False)
    p.add_argument("--kd", type=float, help="dynamic load coefficient kd of eq. 15 [-]")
    p.add_argument("--nd", type=float, help="eq. 15's load cycles per revolution nd (the wear march rounds it) [-]")


def wheel_kwargs(args) -> dict:
    """The one-wheel options as keyword arguments of :mod:`fleetwear.analysis.studies`."""
    return {"diameter_mm": args.diameter_mm, "load_kn": args.load_kn,
            "damping_ratio": args.damping_ratio, "kd": args.kd, "nd": args.nd}


def options_record(args) -> dict:
    """The command's options, as recorded in the metadata of the files it writes."""
    return {k: v for k, v in vars(args).items() if k not in ("json", "handler")}
