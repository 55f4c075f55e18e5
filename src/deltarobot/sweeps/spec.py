"""Sweep files: a base scenario, axes over its settings, a Monte-Carlo count, one seed.

A sweep file (TOML)::

    name = "robustness"
    base = "default"              # a built-in scenario or a scenario file (relative to here)
    seed = 2024                   # master seed of every draw and every case's run seed
    cases = 40                    # Monte-Carlo samples; the grid axes multiply them
    paired = true                 # the grid cases of one sample share its draws (default)

    [base_overrides.plant]        # changes to the base scenario, any of its sections
    kind = "model"

    [[axis]]                      # a grid axis: every value
    key = "control.controllers"
    values = ["pid", "mpc"]

    [[axis]]                      # a random axis: one draw per Monte-Carlo sample
    key = "robot.payload"
    distribution = "uniform"      # uniform (low, high) | normal (mean, std; optional low,
    low = 0.0                     # high truncate it) | loguniform (low, high > 0) |
    high = 3.0                    # choice (values, optional weights)

    [summary]                     # optional: how the summary ranks the worst cases
    metric = "cart_err_max"
    worst = 10

Axis keys are the dotted scenario keys of :data:`deltarobot.scenario.SCHEMA`
(``robot.payload``, ``sensors.encoder_bits``, ``trajectory.cycle_time``, ...), plus
``control.controllers`` (the controller a case runs: each case runs exactly one) and
``control.options.NAME.OPTION`` (an option of controller NAME, e.g. a gain; it only
affects the cases that run NAME). Without a ``control.controllers`` axis, every
controller of the base scenario is a grid axis of its own (the last, fastest-varying).
On an integer key (``sensors.encoder_bits``, ``control.compute_delay``, ...) a uniform
draw is a whole number in [low, high] and the other draws are rounded.

Cases. Case ``case_id = sample * n_grid + grid_index`` (grid index over the grid axes in
file order, the last fastest), so ids do not change when ``cases`` grows. The draws
and the run seed of Monte-Carlo sample ``j`` come from child ``j`` of
``SeedSequence(seed).spawn(...)`` (with ``paired = false``: child ``case_id``); that
child is spawned in two again, the first for the random axes (``default_rng``, the
axes drawn in file order), the second for the scenario's seed (sensor noise). Any
case can thus be rebuilt alone from the file and its id. With ``paired = true`` the
controllers of one sample meet the same payload, friction and noise: a paired
comparison, which takes far fewer samples to rank controllers than independent draws.

Everything that can be checked before a run is checked by :func:`load_sweep`, which
raises :class:`~deltarobot.errors.ConfigError` naming the file, the key and the value:
the keys, the axes (each grid value and each distribution's bounds applied to the
base), and the base scenario itself, the nominal case, with the sweep's controllers
(:meth:`Scenario.check`: reachable, feasible unless ``check_feasible = false``, every
controller builds). A value that only a drawn case meets (a payload drawn negative,
a gain its controller rejects) fails that case at run time, recorded with its error.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import math
import tomllib
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..control import controller_class, option_names
from ..errors import ConfigError, DeltaError
from ..metrics import KEYS
from ..scenario import SCHEMA, Scenario, builtin_scenarios, load_scenario
from ..util import jsonable

__all__ = ["CONTROLLERS_KEY", "DISTRIBUTIONS", "Axis", "Case", "SweepSpec", "load_sweep"]

DISTRIBUTIONS = ("uniform", "normal", "loguniform", "choice")
CONTROLLERS_KEY = "control.controllers"
_OPTIONS_PREFIX = "control.options."
_TOP = ("name", "description", "base", "base_overrides", "seed", "cases", "paired", "axis",
        "summary")
_AXIS = ("key", "values", "distribution", "low", "high", "mean", "std", "weights")
_PARAMS = {"uniform": ("low", "high"), "loguniform": ("low", "high"),
           "normal": ("mean", "std", "low", "high"), "choice": ("values", "weights")}
_SUMMARY = {"metric": "cart_err_max", "worst": 10}
_MAX_SEED = 2**63 - 1
_MIN_TRUNC_PROB = 1e-3  # a truncated normal must keep this much of its mass
_MAX_CASES = 10**12


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


@dataclass(frozen=True)
class Axis:
    """One axis of a sweep: a grid (``values``) or a distribution.

    Attributes
    ----------
    key : str
        Dotted scenario key, e.g. ``"robot.payload"``.
    values : tuple or None
        The grid values, or the values of a ``choice``.
    distribution : str or None
        None for a grid, else one of :data:`DISTRIBUTIONS`.
    low, high, mean, std : float or None
        Parameters of the distribution, in the key's own unit (SI).
    weights : tuple of float or None
        ``choice``: relative probabilities (default equal).
    integer : bool
        The key takes whole numbers.
    """

    key: str
    values: tuple[Any, ...] | None = None
    distribution: str | None = None
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    std: float | None = None
    weights: tuple[float, ...] | None = None
    integer: bool = False

    @property
    def is_grid(self) -> bool:
        return self.distribution is None

    def draw(self, rng: np.random.Generator) -> Any:
        """One value from this (random) axis, a plain Python value."""
        d = self.distribution
        if d == "choice":
            assert self.values is not None
            p = None
            if self.weights is not None:
                w = np.asarray(self.weights, dtype=np.float64)
                p = w / w.sum()
            return self.values[int(rng.choice(len(self.values), p=p))]
        if d == "uniform":
            assert self.low is not None and self.high is not None
            if self.integer:
                return int(rng.integers(int(self.low), int(self.high), endpoint=True))
            return float(rng.uniform(self.low, self.high))
        if d == "loguniform":
            assert self.low is not None and self.high is not None
            x = float(math.exp(rng.uniform(math.log(self.low), math.log(self.high))))
            return self._integer(x)
        if d == "normal":
            assert self.mean is not None and self.std is not None
            lo = -math.inf if self.low is None else self.low
            hi = math.inf if self.high is None else self.high
            while True:  # rejection: load_sweep checked that >= 0.1 % of the mass is kept
                x = float(rng.normal(self.mean, self.std))
                if lo <= x <= hi:
                    return self._integer(x)
        raise AssertionError(f"a grid axis has no draws: {self.key}")

    def _integer(self, x: float) -> Any:
        return int(round(x)) if self.integer else x

    def to_dict(self) -> dict[str, Any]:
        """The axis as written in a sweep file (only the keys that are set)."""
        out: dict[str, Any] = {"key": self.key}
        for f in ("distribution", "low", "high", "mean", "std"):
            v = getattr(self, f)
            if v is not None:
                out[f] = v
        if self.values is not None:
            out["values"] = list(self.values)
        if self.weights is not None:
            out["weights"] = list(self.weights)
        return out


@dataclass(frozen=True)
class Case:
    """One run of a sweep: one controller on one scenario.

    Attributes
    ----------
    case_id : int
        ``sample * n_grid + grid_index``; unique and stable within a sweep.
    sample : int
        Monte-Carlo sample (0 .. cases - 1).
    grid_index : int
        Index into the product of the grid axes.
    seed : int
        The scenario's seed for this run (sensor noise), in [0, 2^63).
    values : dict
        Axis key -> value of this case (``control.controllers`` -> the controller name).
    """

    case_id: int
    sample: int
    grid_index: int
    seed: int
    values: dict[str, Any]

    @property
    def controller(self) -> str:
        return str(self.values[CONTROLLERS_KEY])

    def to_dict(self) -> dict[str, Any]:
        return {"case_id": self.case_id, "sample": self.sample, "grid_index": self.grid_index,
                "seed": self.seed, "values": copy.deepcopy(self.values)}


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep (see the module doc). Build it with :func:`load_sweep`."""

    name: str
    description: str
    source: str
    base: Scenario  #: the base scenario, with [base_overrides] applied
    axes: tuple[Axis, ...]
    cases: int  #: Monte-Carlo samples
    seed: int
    paired: bool
    summary: dict[str, Any]
    document: dict[str, Any]  #: the sweep as data (the file's keys, defaults filled in)

    # -- shape ------------------------------------------------------------------------
    @property
    def grid_axes(self) -> tuple[Axis, ...]:
        return tuple(a for a in self.axes if a.is_grid)

    @property
    def random_axes(self) -> tuple[Axis, ...]:
        return tuple(a for a in self.axes if not a.is_grid)

    @property
    def n_grid(self) -> int:
        """Cases per Monte-Carlo sample: the product of the grid axes' lengths."""
        return math.prod(len(a.values or ()) for a in self.grid_axes)

    @property
    def n_cases(self) -> int:
        return self.n_grid * self.cases

    @property
    def axis_keys(self) -> tuple[str, ...]:
        return tuple(a.key for a in self.axes)

    @property
    def controllers(self) -> tuple[str, ...]:
        """Every controller a case of this sweep may run."""
        ax = next(a for a in self.axes if a.key == CONTROLLERS_KEY)
        return tuple(ax.values or ())

    def with_cases(self, cases: int) -> SweepSpec:
        """The same sweep with another Monte-Carlo count (``--cases N``)."""
        n = _check_cases(cases, self.source, "cases")
        doc = copy.deepcopy(self.document)
        doc["cases"] = n
        return dataclasses.replace(self, cases=n, document=doc)

    def fingerprint(self) -> str:
        """A hash of everything that defines the cases except their count: two specs
        with the same fingerprint give the same case for the same id."""
        known = self.__dict__.get("_fingerprint")
        if known is not None:
            return str(known)
        doc = {k: v for k, v in self.document.items() if k not in ("cases", "summary")}
        doc["base_settings"] = self.base.to_dict()
        text = json.dumps(jsonable(doc, nan_to_none=False), sort_keys=True)
        fp = hashlib.sha256(text.encode()).hexdigest()[:16]
        object.__setattr__(self, "_fingerprint", fp)  # the fields are frozen: computed once
        return fp

    # -- cases ------------------------------------------------------------------------
    def case(self, case_id: int) -> Case:
        """Case `case_id` alone (its draws and seed do not depend on any other case)."""
        if isinstance(case_id, bool) or not isinstance(case_id, int | np.integer) or not (
                0 <= case_id < self.n_cases):
            raise ConfigError(f"case id {case_id!r} does not exist; valid: 0 to "
                              f"{self.n_cases - 1} ({self.cases} samples x {self.n_grid} grid "
                              "points)", source=self.source, key="case")
        case_id = int(case_id)
        sample, grid_index = divmod(case_id, self.n_grid)
        values: dict[str, Any] = {}
        grid = self.grid_axes
        sizes = [len(a.values or ()) for a in grid]
        rem = grid_index
        picks: dict[str, Any] = {}
        for ax, n in zip(reversed(grid), reversed(sizes), strict=True):
            rem, k = divmod(rem, n)
            assert ax.values is not None
            picks[ax.key] = copy.deepcopy(ax.values[k])
        root = np.random.SeedSequence(self.seed,
                                      spawn_key=(sample if self.paired else case_id,))
        draws_ss, run_ss = root.spawn(2)
        rng = np.random.default_rng(draws_ss)
        for ax in self.axes:  # file order; the random ones consume the generator in order
            values[ax.key] = picks[ax.key] if ax.is_grid else jsonable(ax.draw(rng))
        seed = int(run_ss.generate_state(1, np.uint64)[0] >> np.uint64(1))
        return Case(case_id=case_id, sample=sample, grid_index=grid_index, seed=seed,
                    values=values)

    def iter_cases(self, skip: Iterable[int] = ()) -> Iterator[Case]:
        """Every case in id order, except the ids in `skip`."""
        skipped = set(skip)
        for i in range(self.n_cases):
            if i not in skipped:
                yield self.case(i)

    def scenario(self, case: Case) -> Scenario:
        """The scenario of `case`: the base with the case's values and seed, validated
        (a value the scenario rejects raises :class:`ConfigError`)."""
        from ..memo import SCENARIOS, settings_key

        source = f"{self.source} case {case.case_id}"
        if CONTROLLERS_KEY not in case.values:
            sc = self.base.with_values(_scenario_values(case.values), source=source)
        else:
            # the cases of one sample differ only in their controller (already checked
            # against the base by load_sweep): the sample's scenario is validated once
            # per process, and each case sets its one controller on a copy
            others = {k: v for k, v in case.values.items() if k != CONTROLLERS_KEY}
            sample = SCENARIOS.get(
                settings_key(self.fingerprint(), others),
                lambda: self.base.with_values(_scenario_values(case.values), source=source))
            sc = dataclasses.replace(sample, settings={
                **sample.settings,
                "control": {**sample.settings["control"], "controllers": [case.controller]}})
        settings = dict(sc.settings)
        settings["seed"] = int(case.seed)
        return dataclasses.replace(sc, settings=settings, source=source)


def _scenario_values(values: Mapping[str, Any]) -> dict[str, Any]:
    """A case's axis values as :meth:`Scenario.with_values` keys (a case's controller
    is the scenario's one-element controller list)."""
    return {k: [v] if k == CONTROLLERS_KEY else v for k, v in values.items()}


# -- loading and validation ------------------------------------------------------------
def _check_cases(cases: Any, source: str, key: str) -> int:
    if isinstance(cases, bool) or not isinstance(cases, int | np.integer) or not (
            1 <= cases <= _MAX_CASES):
        raise ConfigError(f"= {cases!r} is not a valid Monte-Carlo count; valid: a whole "
                          f"number in [1, {_MAX_CASES:g}]", source=source, key=key)
    return int(cases)


def _strip(exc: ConfigError) -> str:
    text = str(exc)
    pre = f"{exc.source}: "
    return text[len(pre):] if text.startswith(pre) else text


class _Loader:
    def __init__(self, source: str) -> None:
        self.source = source

    def err(self, key: str | None, msg: str) -> ConfigError:
        return ConfigError(msg, source=self.source, key=key)

    def number(self, raw: Mapping[str, Any], name: str, where: str, *,
               required: bool = True) -> float | None:
        if name not in raw:
            if required:
                raise self.err(where, f"needs {name} = NUMBER")
            return None
        v = raw[name]
        if not _is_number(v) or not math.isfinite(v):
            raise self.err(where, f"{name} = {v!r} is not a finite number")
        return float(v)

    # the kind of value a dotted key takes: "int", "float", "controller", "option", other
    def key_kind(self, key: Any, where: str) -> str:
        if not isinstance(key, str) or not key:
            raise self.err(where, f"key = {key!r} must be a dotted scenario key such as "
                                  "'robot.payload'")
        if key == CONTROLLERS_KEY:
            return "controller"
        if key.startswith(_OPTIONS_PREFIX):
            name, _, opt = key[len(_OPTIONS_PREFIX):].rpartition(".")
            if not name or not opt:
                raise self.err(where, f"key = {key!r}: a controller option is "
                                      "'control.options.NAME.OPTION'")
            try:
                valid = option_names(name)
            except DeltaError as exc:
                raise self.err(where, f"key = {key!r}: {exc}") from None
            if opt not in valid:
                raise self.err(where, f"key = {key!r}: {name} has no option {opt!r}; "
                                      f"valid: {', '.join(valid)}")
            return "option"
        sec, _, k = key.partition(".")
        sections = sorted(s for s in SCHEMA if s)
        if not k or sec not in sections:
            raise self.err(where, f"key = {key!r} is not a scenario key; valid: SECTION.KEY "
                                  f"with SECTION one of {', '.join(sections)} (the seed comes "
                                  "from the sweep's seed)")
        if k not in SCHEMA[sec]:
            raise self.err(where, f"key = {key!r}: [{sec}] has no key {k!r}; valid: "
                                  f"{', '.join(SCHEMA[sec])}")
        if key == "control.options":
            raise self.err(where, "key = 'control.options': vary one option at a time, "
                                  "'control.options.NAME.OPTION'")
        kind = SCHEMA[sec][k].kind
        return "int" if kind is int else "float" if kind is float else "other"

    def value_ok(self, base: Scenario, key: str, value: Any, where: str, what: str) -> None:
        """Raise naming the sweep file, the axis and the value if the scenario rejects
        `value` for `key`."""
        if key == CONTROLLERS_KEY:
            try:
                controller_class(value)
            except DeltaError as exc:
                raise self.err(where, f"{what} {value!r} is not a controller: {exc}") from None
            return
        if key.startswith(_OPTIONS_PREFIX):
            return  # validated by the controller when a case builds it
        try:
            base.with_values(_scenario_values({key: value}))
        except ConfigError as exc:
            raise self.err(where, f"{what} {value!r} is rejected by the scenario: "
                                  f"{_strip(exc)}") from None

    def axis(self, i: int, raw: Any, base: Scenario) -> Axis:
        where = f"axis {i + 1}"
        if not isinstance(raw, Mapping):
            raise self.err(where, f"must be a table ([[axis]] key = ..., values = [...]), "
                                  f"not {raw!r}")
        bad = sorted(set(raw) - set(_AXIS))
        if bad:
            raise self.err(where, f"unknown key {bad[0]!r}; valid: {', '.join(_AXIS)}")
        if "key" not in raw:
            raise self.err(where, "needs key = 'SECTION.KEY'")
        key = raw["key"]
        kind = self.key_kind(key, where)
        where = f"axis {i + 1} ({key})"
        dist = raw.get("distribution")
        if dist is None:
            extra = sorted(set(raw) - {"key", "values"})
            if extra:
                raise self.err(where, f"{extra[0]} needs a distribution; a grid axis has only "
                                      "key and values")
            vals = raw.get("values")
            if not isinstance(vals, list) or not vals:
                raise self.err(where, f"values = {vals!r}: a grid axis needs a non-empty list "
                                      "of values (or give a distribution: "
                                      f"{', '.join(DISTRIBUTIONS)})")
            for v in vals:
                self.value_ok(base, key, v, where, "value")
            if kind == "controller" and len(set(vals)) != len(vals):
                raise self.err(where, f"values = {vals!r} names a controller twice")
            return Axis(key=key, values=tuple(copy.deepcopy(vals)), integer=kind == "int")
        if dist not in DISTRIBUTIONS:
            raise self.err(where, f"distribution = {dist!r} is not valid; valid: "
                                  f"{', '.join(DISTRIBUTIONS)}")
        allowed = {"key", "distribution", *_PARAMS[dist]}
        extra = sorted(set(raw) - allowed)
        if extra:
            raise self.err(where, f"{extra[0]} is not a parameter of {dist!r}; valid: "
                                  f"{', '.join(_PARAMS[dist])}")
        if dist == "choice":
            vals = raw.get("values")
            if not isinstance(vals, list) or not vals:
                raise self.err(where, f"values = {vals!r}: choice needs a non-empty list")
            for v in vals:
                self.value_ok(base, key, v, where, "value")
            weights = raw.get("weights")
            if weights is not None:
                if not (isinstance(weights, list) and len(weights) == len(vals)
                        and all(_is_number(w) and math.isfinite(w) and w >= 0 for w in weights)
                        and sum(weights) > 0):
                    raise self.err(where, f"weights = {weights!r}: valid: {len(vals)} numbers "
                                          ">= 0, not all zero (one per value)")
                weights = tuple(float(w) for w in weights)
            return Axis(key=key, values=tuple(copy.deepcopy(vals)), distribution=dist,
                        weights=weights, integer=kind == "int")
        if kind in ("controller", "other"):
            raise self.err(where, f"distribution = {dist!r} draws numbers, but {key} takes "
                                  "names or lists; use values = [...] or distribution = "
                                  "'choice'")
        integer = kind == "int"
        if dist in ("uniform", "loguniform"):
            lo = self.number(raw, "low", where)
            hi = self.number(raw, "high", where)
            assert lo is not None and hi is not None
            if not lo < hi:
                raise self.err(where, f"low = {lo!r}, high = {hi!r}: valid: low < high")
            if dist == "loguniform" and lo <= 0:
                raise self.err(where, f"low = {lo!r}: loguniform needs 0 < low < high")
            if integer and dist == "uniform" and not (lo.is_integer() and hi.is_integer()):
                raise self.err(where, f"low = {lo!r}, high = {hi!r}: {key} takes whole "
                                      "numbers, so low and high must be whole numbers")
            for name, v in (("low", lo), ("high", hi)):
                self.value_ok(base, key, int(round(v)) if integer else v, where,
                              f"{name} =")
            return Axis(key=key, distribution=dist, low=lo, high=hi, integer=integer)
        # normal
        mean = self.number(raw, "mean", where)
        std = self.number(raw, "std", where)
        assert mean is not None and std is not None
        if not std > 0:
            raise self.err(where, f"std = {std!r}: valid: std > 0")
        lo = self.number(raw, "low", where, required=False)
        hi = self.number(raw, "high", where, required=False)
        if lo is not None and hi is not None and not lo < hi:
            raise self.err(where, f"low = {lo!r}, high = {hi!r}: valid: low < high")

        def cdf(x: float | None, default: float) -> float:
            return default if x is None else 0.5 * (1 + math.erf((x - mean) / (std * 2**0.5)))

        kept = cdf(hi, 1.0) - cdf(lo, 0.0)
        if kept < _MIN_TRUNC_PROB:
            raise self.err(where, f"low = {lo!r}, high = {hi!r} keep {kept:.2g} of "
                                  f"normal(mean = {mean!r}, std = {std!r}); valid: bounds "
                                  f"that keep at least {_MIN_TRUNC_PROB:g} of it")
        for name, v in (("low", lo), ("high", hi), ("mean", mean)):
            if v is not None:
                self.value_ok(base, key, int(round(v)) if integer else v, where, f"{name} =")
        return Axis(key=key, distribution=dist, mean=mean, std=std, low=lo, high=hi,
                    integer=integer)


def _base_scenario(ld: _Loader, base: Any, folder: Path) -> Scenario:
    if not isinstance(base, str) or not base:
        raise ld.err("base", f"= {base!r}: valid: a built-in scenario "
                             f"({', '.join(builtin_scenarios())}) or a scenario file")
    if base in builtin_scenarios():
        return load_scenario(base)
    path = Path(base)
    path = path if path.is_absolute() else folder / path
    if not path.is_file():
        raise ld.err("base", f"= {base!r} is neither a built-in scenario "
                             f"({', '.join(builtin_scenarios())}) nor a file ({str(path)!r} "
                             "does not exist)")
    return load_scenario(path)


def load_sweep(x: str | Path | Mapping[str, Any], *, cases: int | None = None,
               base_dir: str | Path | None = None,
               values: Mapping[str, Any] | None = None) -> SweepSpec:
    """Read and validate a sweep file (or a dict of the same layout).

    Parameters
    ----------
    x : str, Path or dict
        A sweep TOML file, or its content as a dict.
    cases : int, optional
        Monte-Carlo count instead of the file's ``cases`` (the CLI's ``--cases N``).
    base_dir : str or Path, optional
        For a dict: the folder a relative ``base`` file starts from (default: the
        working folder).
    values : dict, optional
        Dotted scenario keys to set on the base scenario after ``[base_overrides]`` (the
        CLI's ``--set``); recorded in the sweep's document under ``"set"``.

    Returns
    -------
    SweepSpec

    Raises
    ------
    ConfigError
        Naming the file, the key and the value: unknown keys, an unknown axis key or
        controller option, a distribution or parameter that is not valid, an axis value
        (or distribution bound) that the scenario rejects, a count below 1, an unusable
        base scenario or [base_overrides].
    """
    if isinstance(x, Mapping):
        source, folder, data = "<dict>", Path(base_dir or "."), dict(x)
    else:
        path = Path(x)
        source, folder = str(path), path.parent
        if not path.is_file():
            raise ConfigError("no such sweep file", source=source)
        try:
            data = tomllib.loads(path.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"not valid TOML: {exc}", source=source) from None
    ld = _Loader(source)
    bad = sorted(set(data) - set(_TOP))
    if bad:
        raise ld.err(None, f"unknown key {bad[0]!r}; valid: {', '.join(_TOP)}")
    if "base" not in data:
        raise ld.err("base", "is missing: base = 'default' (a built-in scenario) or "
                             "'my_scenario.toml'")
    base = _base_scenario(ld, data["base"], folder)
    bo = data.get("base_overrides", {})
    if not isinstance(bo, Mapping) or not all(isinstance(v, Mapping) for v in bo.values()):
        raise ld.err("base_overrides", f"= {bo!r}: valid: tables of scenario sections, e.g. "
                                       "[base_overrides.plant] kind = 'model'")
    if bo:
        top = sorted(k for k in bo if k not in SCHEMA or not k)
        if top:
            raise ld.err(f"base_overrides.{top[0]}",
                         f"is not a scenario section; valid: {', '.join(s for s in SCHEMA if s)}")
        try:
            base = base.with_overrides(**{k: dict(v) for k, v in bo.items()})
        except ConfigError as exc:
            key = f"base_overrides.{exc.key}" if exc.key else "base_overrides"
            raise ld.err(key, f"makes the base scenario invalid: {_strip(exc)}") from None
    if values:
        base = base.with_values(values, source="--set")
    name = data.get("name", Path(source).stem if source != "<dict>" else "sweep")
    desc = data.get("description", "")
    for k, v in (("name", name), ("description", desc)):
        if not isinstance(v, str):
            raise ld.err(k, f"= {v!r} is not text")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= _MAX_SEED:
        raise ld.err("seed", f"= {seed!r}; valid: a whole number in [0, 2^63 - 1]")
    n = _check_cases(cases if cases is not None else data.get("cases", 1), source,
                     "cases" if cases is None else "--cases")
    paired = data.get("paired", True)
    if not isinstance(paired, bool):
        raise ld.err("paired", f"= {paired!r} is not true/false")
    raw_axes = data.get("axis", [])
    if not isinstance(raw_axes, list):
        raise ld.err("axis", f"= {raw_axes!r}: write each axis as an [[axis]] table")
    axes = [ld.axis(i, a, base) for i, a in enumerate(raw_axes)]
    seen: set[str] = set()
    for i, a in enumerate(axes):
        if a.key in seen:
            raise ld.err(f"axis {i + 1} ({a.key})", f"key = {a.key!r} appears twice")
        seen.add(a.key)
    if CONTROLLERS_KEY not in seen:
        axes.append(Axis(key=CONTROLLERS_KEY,
                         values=tuple(base["control"]["controllers"])))
    ctrl_axis = next(a for a in axes if a.key == CONTROLLERS_KEY)
    try:  # the nominal case must pass: reachable, feasible, every controller builds
        base.with_overrides(control={"controllers": list(ctrl_axis.values or ())}).check()
    except ConfigError as exc:
        raise ld.err("base", f"the base scenario (with base_overrides) fails its checks: "
                             f"{_strip(exc)}") from None
    summ = data.get("summary", {})
    if not isinstance(summ, Mapping):
        raise ld.err("summary", f"= {summ!r} must be a table")
    bad = sorted(set(summ) - set(_SUMMARY))
    if bad:
        raise ld.err("summary", f"unknown key {bad[0]!r}; valid: {', '.join(_SUMMARY)}")
    summary = {**_SUMMARY, **summ}
    # and the last cycle's error of a periodic reference (the summary's LAST_CYCLE)
    numeric = [k for k in KEYS if k not in ("diverged", "diverged_at")] + ["cart_err_max_last"]
    if summary["metric"] not in numeric:
        raise ld.err("summary.metric", f"= {summary['metric']!r}; valid: {', '.join(numeric)}")
    w = summary["worst"]
    if isinstance(w, bool) or not isinstance(w, int) or not 1 <= w <= 1000:
        raise ld.err("summary.worst", f"= {w!r}; valid: a whole number in [1, 1000]")
    doc = {"name": name, "description": desc, "base": data["base"],
           "base_overrides": jsonable(bo, nan_to_none=False), "seed": seed, "cases": n,
           "paired": paired,
           "axis": [a.to_dict() for a in axes], "summary": summary}
    if values:
        doc["set"] = jsonable(dict(values), nan_to_none=False)
    spec = SweepSpec(name=name, description=desc, source=source, base=base,
                     axes=tuple(axes), cases=n, seed=seed, paired=paired, summary=summary,
                     document=doc)
    if spec.n_cases > _MAX_CASES:
        raise ld.err("cases", f"{n} samples x {spec.n_grid} grid points = {spec.n_cases} "
                              f"cases; valid: at most {_MAX_CASES:g}")
    return spec
