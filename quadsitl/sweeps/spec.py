"""A sweep's spec: which flights `quadsitl sweep` flies, read from TOML and checked before any flies.

    [run]      options of `quadsitl run` fixed for every flight (long option names, dashes or underscores;
               a controller parameter as "set.FIELD")
    [grid]     lists of values: every combination
    [random]   `samples` draws at every grid point, reproducible from `draw_seed`, of options given a
               distribution: { uniform = [lo, hi] }, { normal = [mean, sd] }, { integers = [lo, hi] }
               (both ends included), { choice = [a, b, ...] }

Each value is checked alone as the command line checks it (`quadsitl.engines.options`): an unknown option, a
wrong type, a value out of its range, an empty list, a bad distribution refuse the spec, naming the key
and the reason. A combination that cannot fly (a table too big for the chip's RAM, say) is not the
spec's fault: it becomes that flight's row, with its error.

A spec is also bounded before anything is built from it: its file (`MAX_SPEC_BYTES`), its flights
(`MAX_FLIGHTS`: the grid's product times `samples`, counted, not listed) and how deep its values nest
(`MAX_DEPTH`), so that no spec grows the sweep's memory or its stack without bound.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from autopilot.params import FIELDS
from quadsitl.engines import options as run_options
from quadsitl.engines.config import RunConfig

SET = "set."  # a controller parameter's key: "set.K1"
DISTRIBUTIONS = ("uniform", "normal", "integers", "choice")
_NOT_OPTIONS = {"out"}  # where a flight's files go is the sweep's business
MAX_SPEC_BYTES = 256 * 1024  # a spec is a few hundred bytes; its values are each checked, ~0.2 ms each
MAX_FLIGHTS = 100_000  # a list of them in memory (~1 kB each) and a day or more of flights on a few cores
MAX_DEPTH = 8  # a table, a distribution, its list, a value's list, its channels' lists, a number: 6 deep


class SpecError(ValueError):
    """A spec that cannot be swept: the key and the reason."""


@dataclass(frozen=True)
class Flight:
    """One flight of a sweep: the spec's values for it (by key) and its `quadsitl run` command line."""

    values: dict[str, Any]
    argv: tuple[str, ...]
    point: tuple[Any, ...] = ()  # its grid point (the grid's values in the grid's key order)
    draw: int = 0  # which of the point's random draws


@dataclass(frozen=True)
class Spec:
    fixed: dict[str, Any] = field(default_factory=dict)
    grid: dict[str, list[Any]] = field(default_factory=dict)
    random: dict[str, tuple[str, list[Any]]] = field(default_factory=dict)  # key: (distribution, args)
    samples: int = 1
    draw_seed: int = 0

    def flights(self) -> list[Flight]:
        """Every flight, in order: grid points in the order of the grid's lists, the draws of each."""
        rng = np.random.default_rng(self.draw_seed)
        out = []
        keys = list(self.grid)
        for point in itertools.product(*(self.grid[k] for k in keys)):
            for d in range(self.samples):
                values = dict(self.fixed) | dict(zip(keys, point, strict=True))
                values |= {k: _draw(rng, dist, args) for k, (dist, args) in self.random.items()}
                out.append(Flight(values, argv(values), tuple(point), d))
        return out


def argv(values: dict[str, Any]) -> tuple[str, ...]:
    """The `quadsitl run` command line of these values."""
    out: list[str] = []
    for key, v in values.items():
        if key.startswith(SET):
            out += ["--set", f"{key[len(SET):]}={_text(v)}"]
        else:  # joined: a value such as -1e-05 would read as an option of its own
            out.append(f"{_LONG[key]}={_text(v)}")
    return tuple(out)


def _text(v: Any) -> str:
    """A TOML value as the command line writes it: lists comma-separated, the inputs' channels by ';'."""
    if isinstance(v, list):
        return ";".join(_text(x) for x in v) if v and isinstance(v[0], list) else ",".join(map(str, v))
    return str(v)


def config(flight: Flight) -> RunConfig:
    """The RunConfig a flight flies (ValueError: a combination that cannot fly)."""
    return run_options.config(_PARSER.parse_args(list(flight.argv)))


def options(flight: Flight) -> dict[str, Any]:
    """Every option of `quadsitl run` as this flight has it (the defaults for those the spec leaves),
    and the controller parameters it sets: a results table's columns. A flight the command line refuses
    (a draw out of its option's range) has the spec's own values (ValueError from `config` says why)."""
    given = {k: v if isinstance(v, bool | int | float | str) else _text(v) for k, v in flight.values.items()}
    try:
        ns = vars(_PARSER.parse_args(list(flight.argv)))
    except ValueError:
        return given
    return {k: v for k, v in ns.items() if k != "set"} | {k: v for k, v in given.items() if k.startswith(SET)}


def run_id(cfg: RunConfig) -> str:
    """A flight's identity: a hash of its whole configuration (the same flight, the same id)."""
    text = json.dumps(asdict(cfg), sort_keys=True, default=list)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def load(path: Path) -> Spec:
    """The spec in a file: at most MAX_SPEC_BYTES read (a device such as /dev/zero ends there too)."""
    with open(path, "rb") as f:
        data = f.read(MAX_SPEC_BYTES + 1)
    if len(data) > MAX_SPEC_BYTES:
        raise SpecError(f"{path}: larger than {MAX_SPEC_BYTES} bytes, the most a spec can be "
                        "(quadsitl.sweeps.spec.MAX_SPEC_BYTES)")
    try:
        doc = tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError as e:
        raise SpecError(f"{path}: not TOML: not UTF-8 text ({e})") from None
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"{path}: not TOML: {e}") from None
    except RecursionError:  # the parser recurses a level a bracket
        raise SpecError(f"{path}: nested deeper than a spec can be ({MAX_DEPTH} levels, "
                        "quadsitl.sweeps.spec.MAX_DEPTH)") from None
    return parse(doc)


def _depth(doc: Any) -> int:
    """How deep tables, lists and values nest ([run]'s values are 2 deep), counted without recursing."""
    deepest, stack = 0, [(doc, 0)]
    while stack:
        v, d = stack.pop()
        deepest = max(deepest, d)
        if isinstance(v, dict):
            stack += [(x, d + 1) for x in v.values()]
        elif isinstance(v, list):
            stack += [(x, d + 1) for x in v]
    return deepest


def parse(doc: dict[str, Any]) -> Spec:
    """A spec from its TOML document, every key and value checked."""
    if _depth(doc) > MAX_DEPTH:
        raise SpecError(f"values nested {_depth(doc)} deep; a spec nests at most {MAX_DEPTH} "
                        "(quadsitl.sweeps.spec.MAX_DEPTH)")
    for table in doc:
        if table not in ("run", "grid", "random"):
            raise SpecError(f"[{table}]: unknown table; a spec has [run], [grid] and [random]")
        if not isinstance(doc[table], dict):
            raise SpecError(f"{table}: must be a table ([{table}])")
        if isinstance(doc[table].get("set"), dict):
            raise SpecError(f"[{table}] set: a controller parameter's key is quoted, \"set.FIELD\" = ... "
                            "(unquoted, TOML reads set.FIELD as a table)")
        spelled = [k.replace("-", "_") for k in doc[table]]
        if len(set(spelled)) != len(spelled):
            twice = next(k for k in doc[table] if spelled.count(k.replace("-", "_")) > 1)
            raise SpecError(f"[{table}] {twice}: given twice (dashes and underscores name the same option)")
    fixed = {_key("run", k): v for k, v in doc.get("run", {}).items()}
    grid = {_key("grid", k): v for k, v in doc.get("grid", {}).items()}
    rnd = dict(doc.get("random", {}))
    samples, draw_seed = rnd.pop("samples", None), rnd.pop("draw_seed", 0)
    random = {_key("random", k): _distribution(k, v) for k, v in rnd.items()}
    seen: dict[str, str] = {}
    for table, keys in (("run", fixed), ("grid", grid), ("random", random)):
        for k in keys:
            if k in seen:
                raise SpecError(f"[{table}] {k}: also in [{seen[k]}]; an option is fixed, gridded or drawn")
            seen[k] = table
    for k, v in fixed.items():
        _check_value("run", k, v)
    for k, vs in grid.items():
        if not isinstance(vs, list) or not vs:
            raise SpecError(f"[grid] {k}: needs a non-empty list of values, got {vs!r}")
    if not isinstance(draw_seed, int) or isinstance(draw_seed, bool) or draw_seed < 0:
        raise SpecError(f"[random] draw_seed: needs a whole number >= 0, got {draw_seed!r}")
    if random and samples is None:
        raise SpecError("[random] samples: how many draws at each grid point? (samples = N)")
    if samples is None:
        samples = 1
    if not isinstance(samples, int) or isinstance(samples, bool) or samples < 1:
        raise SpecError(f"[random] samples: needs a whole number of at least 1, got {samples!r}")
    if samples > 1 and not random:
        raise SpecError("[random] samples: draws of nothing (no option has a distribution) would fly one "
                        "flight several times")
    n = samples * math.prod(len(vs) for vs in grid.values())
    if n > MAX_FLIGHTS:
        sizes = " x ".join([*(f"{len(vs)} {k}" for k, vs in grid.items()), f"{samples} samples"])
        raise SpecError(f"{n} flights ({sizes}); a sweep flies at most {MAX_FLIGHTS} "
                        "(quadsitl.sweeps.spec.MAX_FLIGHTS): split it into several specs")
    for k, vs in grid.items():  # (after the count: a list too long is refused before each value is tried)
        for v in vs:
            _check_value("grid", k, v)
    for k, (dist, args) in random.items():  # what each can draw: its choices, its ends or its mean
        for v in args if dist == "choice" else args[:1] if dist == "normal" else args:
            _check_value("random", k, float(v) if dist == "uniform" else v)
    return Spec(fixed, grid, random, samples, draw_seed)


def _key(table: str, key: str) -> str:
    """The key as the spec names it ("payload-t" and "payload_t" alike), if it is an option."""
    if key.startswith(SET):
        name = key[len(SET):]
        if name.split(".")[0] not in FIELDS:
            raise SpecError(f"[{table}] {key}: unknown controller parameter {name!r}; the parameters: "
                            f"{', '.join(FIELDS)}")
        return key
    norm = key.replace("-", "_")
    if norm not in _LONG or norm in _NOT_OPTIONS:
        known = ", ".join(sorted(k for k in _LONG if k not in _NOT_OPTIONS))
        raise SpecError(f"[{table}] {key}: unknown option of quadsitl run; the options: {known}, and "
                        f"set.FIELD for a controller parameter")
    return norm


def _check_value(table: str, key: str, v: Any) -> None:
    """The value alone on `quadsitl run`'s command line (the other options at their defaults)."""
    if isinstance(v, dict) or (isinstance(v, list) and not key.startswith(SET)):
        raise SpecError(f"[{table}] {key}: takes one value, got {v!r}")
    if isinstance(v, bool):
        raise SpecError(f"[{table}] {key}: takes a number or a word, not true/false")
    if isinstance(v, float) and not math.isfinite(v):
        raise SpecError(f"[{table}] {key}: takes a finite number, got {v!r}")
    try:
        config(Flight({key: v}, argv({key: v})))
    except ValueError as e:  # OptionError (argparse's message) or the controller's check
        raise SpecError(f"[{table}] {key} = {v!r}: {e}") from None


def _distribution(key: str, v: Any) -> tuple[str, list[Any]]:
    where = f"[random] {key}"
    if not isinstance(v, dict) or len(v) != 1 or next(iter(v)) not in DISTRIBUTIONS:
        raise SpecError(f"{where}: a distribution is one of {{ uniform = [lo, hi] }}, {{ normal = [mean, sd] "
                        f"}}, {{ integers = [lo, hi] }}, {{ choice = [...] }}; got {v!r}")
    dist, args = next(iter(v.items()))
    if not isinstance(args, list) or not args:
        raise SpecError(f"{where}: {dist} needs a list, got {args!r}")
    if dist == "choice":
        return dist, args
    if len(args) != 2:
        raise SpecError(f"{where}: {dist} needs two numbers, got {args!r}")
    a, b = args
    if dist == "integers":
        if not all(isinstance(x, int) and not isinstance(x, bool) for x in args) or a > b:
            raise SpecError(f"{where}: integers needs two whole numbers lo <= hi, got {args!r}")
        return dist, args
    if not all(isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) for x in args):
        raise SpecError(f"{where}: {dist} needs two finite numbers, got {args!r}")
    if dist == "uniform" and not a < b:
        raise SpecError(f"{where}: uniform needs lo < hi, got {args!r}")
    if dist == "normal" and b < 0:
        raise SpecError(f"{where}: normal needs a standard deviation >= 0, got {b!r}")
    return dist, args


def _draw(rng: np.random.Generator, dist: str, args: list[Any]) -> Any:
    if dist == "uniform":
        return float(rng.uniform(args[0], args[1]))
    if dist == "normal":
        return float(rng.normal(args[0], args[1]))
    if dist == "integers":
        return int(rng.integers(args[0], args[1], endpoint=True))
    return args[int(rng.integers(len(args)))]


_PARSER = run_options.parser()
_LONG = {k: v for k, v in run_options.long_options(_PARSER).items() if k != "set"}  # set.FIELD is apart
