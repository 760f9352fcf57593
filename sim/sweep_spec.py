"""A sweep's specification: its axes, their values, its cells, and each cell's seeds and command.

A sweep flies every cell of a grid (or a random sample of it) over *axes*; each axis is one
``hexsim run`` option (:data:`AXES`), each cell one ``hexsim run`` command line. Axes come
from ``--axis NAME=VALUES`` on the command line or an ``[axes]`` table in a TOML file::

    [sweep]
    seed = 7            # the sweep seed every run's seeds derive from (default 0)
    sample = 20         # fly 20 cells drawn from the grid instead of all of it
    [axes]
    mission = "missions/seed000_test*.plan"
    controller = ["path", "lelkov"]
    noise_seed = "0..9"
    wind = ["0,0,0", "0,5,0"]

A value list is comma separated (``path,lelkov``), except on the vector axes (``wind``,
``gust``), whose values are N,E,D triples separated by ``/`` (``0,0,0/0,5,0``); whole
numbers take ranges ``A..B`` (both included), other numbers ``LO..HI:N`` (N evenly spaced
values); ``mission`` takes glob patterns. In a TOML list each element is one value.

Seeds. ``noise_seed`` and ``turbulence_seed`` are replicate labels: the seed a cell flies
(``--noise``, ``--turbulence-seed``) is derived from the sweep seed and the cell's
*seeded* axes (:func:`derive_seed`, a SHA-256 of their canonical text), so a re-run, or
the command its row records, flies the same noise, and another sweep seed draws new
noise. The controller and the gains are not seeded axes: two controllers in the same
conditions meet the same noise and turbulence, and their difference is not sampling
noise (common random numbers). ``literal_seeds`` flies the labels themselves instead
(``noise_seed = 0..9`` is then ``--noise 0`` .. ``--noise 9``, as ``sim.paper_table``).

A new axis (a new ``hexsim run`` option) is one :class:`Axis` entry in :data:`AXES`;
a new random source one :class:`SeedSource` in :data:`SEED_SOURCES`.
"""

from __future__ import annotations

import glob
import hashlib
import math
import random
import shlex
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field

from hexlink.errors import HexlinkError, UserError
from sim.sweep_conditions import CONDITIONS, condition_settings, set_axes

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on 3.10 only
    import tomli as tomllib

__all__ = ["AXES", "SEED_SOURCES", "Axis", "Cell", "SeedSource", "SweepSpec", "SweepSpecError", "axes_help",
           "derive_seed", "load_spec_file", "parse_axis_argument", "spec_from"]

_MAX_VALUES = 100_000  # per axis: a range that long is a typo
_MAX_CELLS = 10_000_000


class SweepSpecError(UserError):
    """A bad sweep specification, in one sentence."""


# --- value syntax ---------------------------------------------------------------------------


def _number_text(value: float) -> str:
    """The shortest text that reads back to ``value`` (``1.0`` -> ``1``)."""
    if value == int(value) and abs(value) < 1e15:
        return str(int(value))
    return repr(value)


def _float(axis: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise SweepSpecError(f"axis {axis} takes numbers, not {text!r}")
    return value


def _whole(axis: str, text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise SweepSpecError(f"axis {axis} takes whole numbers 0 or more (or ranges A..B), not {text!r}")
    return value


def _expand_whole(axis: str, text: str) -> list[str]:
    """``3`` or ``0..9`` (both ends included)."""
    low, dots, high = text.partition("..")
    if not dots:
        return [str(_whole(axis, text))]
    a, b = _whole(axis, low), _whole(axis, high)
    if b < a or b - a >= _MAX_VALUES:
        raise SweepSpecError(f"axis {axis}: range {text!r} must run upwards over at most {_MAX_VALUES} values")
    return [str(k) for k in range(a, b + 1)]


def _expand_float(axis: str, text: str) -> list[str]:
    """``1.1`` or ``0.8..1.2:5`` (five values, both ends included)."""
    low, dots, rest = text.partition("..")
    if not dots:
        return [_number_text(_float(axis, text))]
    high, colon, count_text = rest.partition(":")
    a, b = _float(axis, low), _float(axis, high)
    try:
        count = int(count_text) if colon else -1
    except ValueError:
        count = -1
    if not 2 <= count <= _MAX_VALUES:
        raise SweepSpecError(f"axis {axis}: a range of numbers is LO..HI:N with N from 2 to {_MAX_VALUES} "
                             f"evenly spaced values, not {text!r}")
    return [_number_text(a + (b - a) * k / (count - 1)) for k in range(count)]


def _vector(axis: str, text: str) -> list[str]:
    parts = text.split(",")
    if len(parts) != 3:
        raise SweepSpecError(f"axis {axis} takes N,E,D triples in m/s separated by / (such as 0,0,0/0,5,0), "
                             f"not {text!r}")
    return [",".join(_number_text(_float(axis, p)) for p in parts)]


def _choice(*choices: str) -> Callable[[str, str], list[str]]:
    def parse(axis: str, text: str) -> list[str]:
        if text not in choices:
            raise SweepSpecError(f"axis {axis} takes {', '.join(choices[:-1])} or {choices[-1]}, not {text!r}")
        return [text]
    return parse


def _or_none(parse: Callable[[str, str], list[str]], word: str = "none") -> Callable[[str, str], list[str]]:
    def either(axis: str, text: str) -> list[str]:
        return [word] if text == word else parse(axis, text)
    return either


def _text(axis: str, text: str) -> list[str]:
    if not text:
        raise SweepSpecError(f"axis {axis} has an empty value")
    return [text]


def _missions(axis: str, text: str) -> list[str]:
    if not glob.has_magic(text):
        return [text]
    found = sorted(glob.glob(text))
    if not found:
        raise SweepSpecError(f"axis {axis}: the pattern {text!r} matches no file")
    return found


def _failures(axis: str, text: str) -> list[str]:
    from sim.rotors import parse_motor_failure

    try:
        failures = [parse_motor_failure(part) for part in text.split("+")]
    except HexlinkError as exc:
        raise SweepSpecError(f"axis {axis}: {exc}") from None
    return ["+".join(f"{f.rotor}@{_number_text(f.time_s)}:{_number_text(f.effectiveness)}" for f in failures)]


# --- the axes -------------------------------------------------------------------------------


def _flag(option: str) -> Callable[[str], list[str]]:
    return lambda value: [] if value in ("none", "default") else [f"{option}={value}"]


@dataclass(frozen=True)
class Axis:
    """One sweep axis: a ``hexsim run`` option and how its values are written.

    ``parse(axis, text)`` turns one value as written into its canonical values (a range or
    a glob gives several; one sentence, :class:`SweepSpecError`, for a bad one);
    ``argv(value)`` is the value's ``hexsim run`` options. ``seeded``: the value enters
    the seed of its cell (False for what is compared under the same noise: controller,
    gains). ``replicate``: the summary pools the cells over it (a seed label).
    ``separator``: between values on the command line."""

    name: str
    syntax: str
    help: str
    parse: Callable[[str, str], list[str]]
    argv: Callable[[str], list[str]]
    seeded: bool = True
    replicate: bool = False
    separator: str = ","


AXES: dict[str, Axis] = {axis.name: axis for axis in (
    Axis("mission", "FILE|GLOB", "mission file (.plan or QGC WPL 110); glob patterns expand", _missions,
         lambda value: [value]),
    Axis("airframe", "NAME|FILE", "planar-hex, omni-hex or an airframe .toml", _text, _flag("--airframe")),
    Axis("controller", "NAME", "controller flown (lelkov, path, stabilize, px4; lyapunov, lyapunov-di, geometric)", _text,
         _flag("--controller"), seeded=False),
    Axis("gains", "FILE|none", "gains file (hexsim tune's), none for the controller's own", _or_none(_text),
         _flag("--gains"), seeded=False),
    Axis("noise_seed", "K|A..B|none", "seed 000 test 5's noise, replicate K (planar-hex)",
         _or_none(_expand_whole), lambda value: [], replicate=True),
    Axis("wind", "N,E,D", "steady wind, NED m/s (values separated by /)", _vector,
         lambda value: [] if value == "0,0,0" else [f"--wind={value}"], separator="/"),
    Axis("gust", "N,E,D", "gust amplitude on top of the wind, NED m/s (values separated by /)", _vector,
         lambda value: [] if value == "0,0,0" else [f"--gust={value}"], separator="/"),
    Axis("gust_period", "S", "period of the gust, s", _expand_float, _flag("--gust-period")),
    Axis("turbulence", "LEVEL", "Dryden turbulence: none, light, moderate or severe",
         _choice("none", "light", "moderate", "severe"), _flag("--turbulence")),
    Axis("turbulence_seed", "K|A..B", "turbulence replicate K", _expand_whole, lambda value: [],
         replicate=True),
    Axis("mass_scale", "F|LO..HI:N", "plant mass over the controller's model", _expand_float,
         lambda value: [] if value == "1" else [f"--plant-mass-scale={value}"]),
    Axis("inertia_scale", "F|LO..HI:N", "plant inertia over the controller's model", _expand_float,
         lambda value: [] if value == "1" else [f"--plant-inertia-scale={value}"]),
    Axis("motor_tau", "S|default", "rotor time constant, s (0: ideal rotors)", _or_none(_expand_float, "default"),
         _flag("--motor-tau")),
    Axis("motor_fail", "I@T[:E][+...]|none", "rotor failures (+ joins several in one run)", _or_none(_failures),
         lambda value: [] if value == "none" else [f"--motor-fail={part}" for part in value.split("+")]),
    Axis("timed", "S|none", "omni-hex: seed 001's schedule, s per item", _or_none(_expand_float),
         _flag("--timed")),
    Axis("max_time", "S|none", "give up after S s of sim time", _or_none(_expand_float), _flag("--max-time")),
    Axis("velocity_products", "on|off", "planar-hex: eq. 5's velocity-product terms in the plant",
         _choice("off", "on"), lambda value: ["--velocity-products"] if value == "on" else []),
    Axis("state", "truth|estimate", "what the controller flies on: the truth, or the navigation filter's estimate",
         _choice("truth", "estimate"), lambda value: [] if value == "truth" else [f"--state={value}"], seeded=False),
    Axis("sensors", "SPEC", "the sensor spec of an estimate-mode run: default, ideal or a .toml file", _text,
         _flag("--sensors")),
    Axis("sensor_seed", "K|A..B", "sensor noise replicate K (estimate mode)", _expand_whole, lambda value: [],
         replicate=True),
    Axis("condition", "NAME", "a named set of conditions: " + ", ".join(CONDITIONS) + " (sim/sweep_conditions.py)",
         _choice(*CONDITIONS), lambda value: []),
    Axis("replicate", "K|A..B", "replicate K of the draws a condition makes (noise, turbulence, sensors)",
         _expand_whole, lambda value: [], replicate=True),
)}
"""Every sweep axis, in the order a cell's command line and its row list them."""


@dataclass(frozen=True)
class SeedSource:
    """A random source a cell may draw from: its ``--option``, the replicate axis labelling
    it (``label_axis``), and ``flown(values)``: whether a cell with these axis values draws
    from it at all (no seed option is written otherwise)."""

    name: str
    option: str
    label_axis: str
    flown: Callable[[Mapping[str, str]], bool]


SEED_SOURCES: tuple[SeedSource, ...] = (
    SeedSource("noise", "--noise", "noise_seed", lambda v: v.get("noise_seed", "none") != "none"),
    SeedSource("turbulence", "--turbulence-seed", "turbulence_seed",
               lambda v: v.get("turbulence", "none") != "none"),
    SeedSource("sensors", "--sensor-seed", "sensor_seed", lambda v: v.get("state", "truth") == "estimate"),
)


def derive_seed(sweep_seed: int, source: str, seed_key: str) -> int:
    """The seed (0 .. 2**32 - 1) of ``source`` in the cell whose seeded axes read
    ``seed_key``, for sweep seed ``sweep_seed``: the first four bytes of a SHA-256, so
    stable across machines, Python versions and hash randomisation."""
    digest = hashlib.sha256(f"hexsim-sweep|{sweep_seed}|{source}|{seed_key}".encode()).digest()
    return int.from_bytes(digest[:4], "big")


# --- cells ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Cell:
    """One run of a sweep: a value per axis (in :data:`AXES` order), its seeds and command."""

    values: tuple[tuple[str, str], ...]
    sweep_seed: int = 0
    literal_seeds: bool = False

    @property
    def key(self) -> str:
        """The cell's canonical text (``axis=value;...``), what a resumed sweep matches rows by."""
        return ";".join(f"{name}={value}" for name, value in self.values)

    def value_map(self) -> dict[str, str]:
        return dict(self.values)

    def settings(self) -> tuple[tuple[str, str], ...]:
        """The values the cell flies, in :data:`AXES` order: its own, and those its
        ``condition`` sets (:mod:`sim.sweep_conditions`)."""
        values = self.value_map()
        if "condition" not in values:
            return self.values
        values.update(condition_settings(values["condition"], values.get("replicate")))
        return tuple((name, values[name]) for name in AXES if name in values)

    @property
    def seed_key(self) -> str:
        """The canonical text of the seeded axes only (see the module docstring)."""
        return ";".join(f"{name}={value}" for name, value in self.values if AXES[name].seeded)

    def seeds(self) -> dict[str, int | None]:
        """The seed each random source flies in this cell (None: it does not draw)."""
        values = dict(self.settings())
        out: dict[str, int | None] = {}
        for source in SEED_SOURCES:
            if not source.flown(values):
                out[source.name] = None
            elif self.literal_seeds:
                label = values.get(source.label_axis)
                out[source.name] = None if label in (None, "none") else int(label)  # None: the run's default
            else:
                out[source.name] = derive_seed(self.sweep_seed, source.name, self.seed_key)
        return out

    def argv(self) -> list[str]:
        """The ``hexsim run`` arguments that fly this cell."""
        argv: list[str] = []
        for name, value in self.settings():
            argv += AXES[name].argv(value)
        for source in SEED_SOURCES:
            seed = self.seeds()[source.name]
            if seed is not None:
                argv.append(f"{source.option}={seed}")
        return argv

    def command(self) -> str:
        """The shell command that flies this cell again, bit for bit."""
        return shlex.join(["hexsim", "run", *self.argv()])


@dataclass(frozen=True)
class SweepSpec:
    """Axes with their canonical values (in :data:`AXES` order), the sweep seed, and
    ``sample``: how many cells to draw from the grid (None: all of it)."""

    axes: tuple[tuple[str, tuple[str, ...]], ...]
    seed: int = 0
    sample: int | None = None
    literal_seeds: bool = False
    names: tuple[str, ...] = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "names", tuple(name for name, _ in self.axes))

    @property
    def grid_size(self) -> int:
        return math.prod(len(values) for _, values in self.axes)

    def cells(self) -> list[Cell]:
        """The grid's cells in order, or ``sample`` of them drawn without replacement from
        a generator seeded by the sweep seed (the same draw every time)."""
        sizes = [len(values) for _, values in self.axes]
        total = self.grid_size
        if self.sample is None or self.sample >= total:
            indices: Iterable[int] = range(total)
        else:
            indices = sorted(random.Random(f"hexsim-sweep-sample|{self.seed}").sample(range(total), self.sample))
        cells = []
        for index in indices:
            picked = []
            for (name, values), size in zip(reversed(self.axes), reversed(sizes)):
                index, k = divmod(index, size)
                picked.append((name, values[k]))
            cells.append(Cell(tuple(reversed(picked)), self.seed, self.literal_seeds))
        return cells


# --- parsing ----------------------------------------------------------------------------------


def _axis(name: str) -> Axis:
    axis = AXES.get(name)
    if axis is None:
        raise SweepSpecError(f"unknown sweep axis {name!r}; the axes are {', '.join(AXES)}")
    return axis


def _values(name: str, raw: object) -> tuple[str, ...]:
    """The canonical values of axis ``name`` from a command-line text or a TOML value."""
    axis = _axis(name)
    if isinstance(raw, str):
        items: list[str] = [part.strip() for part in raw.split(axis.separator)]
    elif isinstance(raw, (list, tuple)):
        items = []
        for element in raw:
            if isinstance(element, bool) or not isinstance(element, (str, int, float)):
                raise SweepSpecError(f"axis {name}: {element!r} is not a value")
            items.append(element if isinstance(element, str) else _number_text(float(element)))
    elif isinstance(raw, (int, float)) and not isinstance(raw, bool):
        items = [_number_text(float(raw))]
    else:
        raise SweepSpecError(f"axis {name} takes a text or a list of values, not {raw!r}")
    values: list[str] = []
    for item in items:
        values += axis.parse(name, item)
    if not values:
        raise SweepSpecError(f"axis {name} has no value")
    if len(set(values)) != len(values):
        repeated = next(v for v in values if values.count(v) > 1)
        raise SweepSpecError(f"axis {name} lists {repeated!r} twice")
    if len(values) > _MAX_VALUES:
        raise SweepSpecError(f"axis {name} has {len(values)} values, more than {_MAX_VALUES}")
    return tuple(values)


def parse_axis_argument(text: str) -> tuple[str, str]:
    """``NAME=VALUES`` of ``--axis`` as (name, values text)."""
    name, equals, values = text.partition("=")
    if not equals:
        raise SweepSpecError(f"--axis takes NAME=VALUES (such as controller=path,lelkov), not {text!r}")
    _axis(name.strip())
    return name.strip(), values


def load_spec_file(path: str) -> dict:
    """The tables of a sweep file: ``{"sweep": {...}, "axes": {...}}``."""
    try:
        with open(path, "rb") as file:
            table = tomllib.load(file)
    except OSError as exc:
        raise SweepSpecError(f"cannot read sweep file {path}: {exc.strerror or exc}") from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise SweepSpecError(f"sweep file {path} is not valid TOML: {exc}") from None
    extra = sorted(set(table) - {"sweep", "axes"})
    if extra:
        raise SweepSpecError(f"sweep file {path} has {', '.join(extra)}; it takes a [sweep] and an [axes] table")
    sweep, axes = table.get("sweep", {}), table.get("axes", {})
    if not isinstance(sweep, dict) or not isinstance(axes, dict):
        raise SweepSpecError(f"sweep file {path}: [sweep] and [axes] must be tables")
    unknown = sorted(set(sweep) - {"seed", "sample", "literal_seeds"})
    if unknown:
        raise SweepSpecError(f"sweep file {path}: [sweep] has unknown keys {', '.join(unknown)}; it takes seed, "
                             "sample and literal_seeds")
    return {"sweep": sweep, "axes": axes}


def _setting(value: object, what: str, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise SweepSpecError(f"{what} takes a whole number from {low} to {high}, not {value!r}")
    return value


def spec_from(file_tables: Mapping | None, axis_arguments: Sequence[str], *, seed: int | None = None,
              sample: int | None = None, literal_seeds: bool | None = None,
              required: Sequence[str] = ("mission",), refused: Sequence[str] = ()) -> SweepSpec:
    """The sweep from a file's tables (:func:`load_spec_file`, or None) and ``--axis``
    arguments (each replaces the file's axis of that name); ``seed``, ``sample`` and
    ``literal_seeds`` given on the command line replace the file's. Every axis in
    ``required`` must be given and none in ``refused`` (one sentence each)."""
    tables = file_tables or {"sweep": {}, "axes": {}}
    raw: dict[str, object] = {}
    for name, value in tables["axes"].items():
        _axis(name)
        raw[name] = value
    given: set[str] = set()
    for text in axis_arguments:
        name, values = parse_axis_argument(text)
        if name in given:
            raise SweepSpecError(f"--axis {name} is given twice; list its values once, separated by "
                                 f"{AXES[name].separator!r}")
        given.add(name)
        raw[name] = values
    for name in required:
        if name not in raw:
            raise SweepSpecError(f"a sweep needs the {name} axis (--axis {name}=...)")
    for name in refused:
        if name in raw:
            raise SweepSpecError(f"the {name} axis is not swept here")
    axes = tuple((name, _values(name, raw[name])) for name in AXES if name in raw)
    conditions = dict(axes).get("condition", ())
    clash = [name for name in set_axes(conditions) if name in raw]
    if clash:
        raise SweepSpecError(f"the condition axis sets {', '.join(clash)} itself; sweep "
                             f"{'it' if len(clash) == 1 else 'them'} without conditions, or label the "
                             "draws with the replicate axis")
    settings = tables["sweep"]
    seed = _setting(settings.get("seed", 0) if seed is None else seed, "the sweep seed", 0, 2 ** 63 - 1)
    sample_value = settings.get("sample") if sample is None else sample
    if sample_value is not None:
        sample_value = _setting(sample_value, "--sample", 1, _MAX_CELLS)
    literal = settings.get("literal_seeds", False) if literal_seeds is None else literal_seeds
    if not isinstance(literal, bool):
        raise SweepSpecError(f"literal_seeds takes true or false, not {literal!r}")
    spec = SweepSpec(axes, seed, sample_value, literal)
    if spec.grid_size > _MAX_CELLS and sample_value is None:
        raise SweepSpecError(f"the grid has {spec.grid_size} cells, more than {_MAX_CELLS}: give --sample N")
    return spec


def axes_help() -> str:
    """The axis table for ``--help``."""
    width = max(len(axis.name) for axis in AXES.values())
    return "\n".join(f"  {axis.name:<{width}}  {axis.syntax:<20} {axis.help}" for axis in AXES.values())

