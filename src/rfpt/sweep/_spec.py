"""Sweep description: a base scenario plus axes -> a grid or a Monte Carlo sample of runs.

A sweep file (TOML)::

    name = "tau_vs_noise"
    base = "vdp_double_compartment_noisy"   # shipped scenario name, or a path relative to
                                            # this file; or an inline [base] table

    [fixed]                                 # optional: overrides applied to every run
    duration = 2.0

    [sweep]
    mode = "grid"                           # "grid" (default) or "monte_carlo"
    samples = 100                           # monte_carlo: draws of the random axes
    seed = 0                                # default seed of the random axes
    chunk_size = 256                        # runs per chunk (one task, one file)
    error_bound = 1.0e6                     # |e| beyond it: the run is diverged and stops
                                            # (default: the scenario's simulation.error_bound)

    [axes]                                  # dotted scenario paths, plus `seed`
    "controller.tau" = [0.5e-3, 1.0e-3, 2.0e-3]                 # a list
    "controller.lambda" = { linspace = [10.0, 20.0], num = 5 }  # evenly spaced, ends included
    "sensor.noise_sigma" = { logspace = [1.0e-5, 1.0e-3], num = 3 }  # geometric, ends incl.
    "plant.m" = { uniform = [1.0, 2.0], num = 4, seed = 7 }     # random draws
    seed = { range = [0, 8] }                                   # integers 0..7 (step 1)

Random axes (``uniform``, ``loguniform``, ``normal = [mean, std]``, ``integers = [lo, hi)``)
draw ``num`` values in grid mode; in Monte Carlo mode they draw ``samples`` values jointly,
along one ``sample`` dimension, while the other axes still span a grid.  A random axis's
generator is ``numpy.random.default_rng(seed)`` with ``seed`` its own, or the sweep's seed
plus the axis's position in ``[axes]``.

Every point is validated through the scenario reader (``scenario_from_dict(apply_overrides(
base, point))``) before any run starts: an unknown parameter, an empty range, a negative
``tau`` fail with a one-line message naming the axis and the value.

The base may also be a robot scenario (a plant of n joints; a shipped one by name): its
points are read and checked the same way; runs of a compiled plant (the closed-form arm, a
URDF robot's rigid-body table: ``kind = "pinocchio"``) go through the batch engine, runs of a
robot stepped in Python (MuJoCo, Pinocchio with ``engine = "pinocchio"``) one by one through
``Scenario.simulate``.  A list entry is addressed by its index
(``"plant.perturbations.0.payload.mass"``).  The metrics are the worst joint's.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import _validate as check
from ..experiments import (
    SCENARIO_DIR,
    Scenario,
    ScenarioError,
    Table,
    apply_overrides,
    resolve_paths,
    scenario_from_dict,
    translate_legacy,
)


class SweepError(check.FieldError):
    """A sweep field or axis is missing, unknown, of the wrong type or out of range (a
    ``ValueError``; ``.path`` is the dotted field)."""


RANDOM_KINDS = ("uniform", "loguniform", "normal", "integers")
DETERMINISTIC_KINDS = ("linspace", "logspace", "range")
SEED_AXIS = "seed"
SAMPLE_DIM = "sample"
MODES = ("grid", "monte_carlo")
MAX_AXIS_VALUES = 10**7
"""Most values one axis (or ``sweep.samples``) may have (checked before anything is drawn)."""
MAX_RUNS = 10**9
"""Most runs a sweep may have."""
MAX_COMBINATIONS = 10**5
"""Most distinct scenario combinations (non-seed axes) validated before a sweep runs."""


@dataclass(frozen=True)
class Axis:
    """One axis: a dotted scenario path and its values.

    ``random`` axes in Monte Carlo mode lie along the ``sample`` dimension.
    """

    name: str
    values: tuple[Any, ...]
    random: bool = False

    @property
    def is_seed(self) -> bool:
        return self.name == SEED_AXIS


@dataclass
class Sweep:
    """A validated sweep: base scenario document, axes, and how to cut it into chunks.

    Attributes
    ----------
    dims : tuple of str
        Dimensions of the result, in order: the grid axes, then ``sample`` (Monte Carlo).
    shape : tuple of int
        Length of each dimension; ``size`` runs in all.
    """

    name: str
    base: dict[str, Any]
    axes: tuple[Axis, ...]
    mode: str
    samples: int
    chunk_size: int
    source: dict[str, Any] = field(repr=False, default_factory=dict)
    error_bound: float | None = None
    """``sweep.error_bound``; ``None``: each run's scenario's (``simulation.error_bound``)."""
    base_dir: Path | None = field(default=None, repr=False)
    _combos: list[Any] = field(default_factory=list, repr=False)
    _combo_of: np.ndarray | None = field(default=None, repr=False)

    @property
    def robot(self) -> bool:
        """Whether the base scenario's plant has more than one joint."""
        from ..experiments._toml_plants import ROBOT_PLANTS

        base = translate_legacy(self.base)
        plant = base.get("plant") if isinstance(base, dict) else None
        return isinstance(plant, dict) and (plant.get("kind") in ROBOT_PLANTS
                                            or plant.get("n_joints", 1) != 1)

    @property
    def n_joints(self) -> int:
        """Joints of the sweep's plant (the largest over its points; 1: one axis)."""
        if self._combo_of is None:
            self.validate()
        return max((int(getattr(sc, "n_joints", 1)) for sc in self._combos), default=1)

    @property
    def metrics_width(self) -> int:
        """Entries of a run's stored metrics row: the run's metrics (layout ``M_*``), for
        n joints followed by each joint's accumulators (``rfpt.sim._loop.n_metrics``)."""
        from ..sim._loop import N_METRICS, n_metrics

        n = self.n_joints
        return N_METRICS if n == 1 else n_metrics(n)

    @property
    def grid_axes(self) -> tuple[Axis, ...]:
        return tuple(a for a in self.axes if not (a.random and self.mode == "monte_carlo"))

    @property
    def sample_axes(self) -> tuple[Axis, ...]:
        return tuple(a for a in self.axes if a.random and self.mode == "monte_carlo")

    @property
    def dims(self) -> tuple[str, ...]:
        d = tuple(a.name for a in self.grid_axes)
        return d + ((SAMPLE_DIM,) if self.mode == "monte_carlo" else ())

    @property
    def shape(self) -> tuple[int, ...]:
        s = tuple(len(a.values) for a in self.grid_axes)
        return s + ((self.samples,) if self.mode == "monte_carlo" else ())

    @property
    def size(self) -> int:
        return int(np.prod(self.shape, dtype=np.int64)) if self.shape else 1

    @property
    def n_chunks(self) -> int:
        return (self.size + self.chunk_size - 1) // self.chunk_size

    def chunk_range(self, c: int) -> range:
        """Flat run indices (C order over ``dims``) of chunk ``c``."""
        return range(c * self.chunk_size, min((c + 1) * self.chunk_size, self.size))

    def point(self, flat: int) -> dict[str, Any]:
        """Overrides of run ``flat`` (C order over ``dims``)."""
        shape = self.shape
        idx = np.unravel_index(flat, shape) if shape else ()
        out: dict[str, Any] = {}
        for a, i in zip(self.grid_axes, idx, strict=False):
            out[a.name] = a.values[int(i)]
        if self.mode == "monte_carlo":
            j = int(idx[-1])
            for a in self.sample_axes:
                out[a.name] = a.values[j]
        return out

    def fingerprint(self) -> str:
        """Hash of everything that defines the runs and their chunking."""
        doc = {"base": self.base, "axes": [[a.name, list(a.values), a.random] for a in self.axes],
               "mode": self.mode, "samples": self.samples, "chunk_size": self.chunk_size}
        if self.error_bound is not None:  # (absent by default: old fingerprints stay valid)
            doc["error_bound"] = self.error_bound
        return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()

    # --- validation of every point, and the run of a flat index ---------------------------
    def validate(self) -> None:
        """Validate every point through the scenario reader (before any run starts).

        The seed is checked on its own (it is independent of the other fields); each
        distinct combination of the other axes is read once.

        Raises
        ------
        SweepError
            Naming the axis (dotted path), the value and the scenario reader's message.
        """
        seed_axis = next((a for a in self.axes if a.is_seed), None)
        if seed_axis is not None:
            for v in seed_axis.values:
                try:
                    Table({"seed": v}, "").integer("seed", min=0, max=2**32 - 1)
                except ScenarioError as exc:
                    raise SweepError(f"axes.seed: value {v!r}: {exc}") from None
        others = [a for a in self.axes if not a.is_seed]
        grid_others = [a for a in others if a in self.grid_axes]
        sample_others = [a for a in others if a in self.sample_axes]
        # combos of non-seed values: grid part x (sample index, if Monte Carlo)
        grid_lists = [range(len(a.values)) for a in grid_others]
        n_sample = self.samples if sample_others else 1
        combos: list[Scenario] = []
        lookup: dict[tuple[int, ...], int] = {}
        for gi in itertools.product(*grid_lists):
            for j in range(n_sample):
                over = {a.name: a.values[i] for a, i in zip(grid_others, gi, strict=True)}
                for a in sample_others:
                    over[a.name] = a.values[j]
                combos.append(self._read_point(over))
                lookup[(*gi, j)] = len(combos) - 1
        self._combos = combos
        # map every flat index to its combo (vectorized over the grid)
        grid = self.grid_axes
        idx = np.indices(self.shape).reshape(len(self.shape), -1) if self.shape else \
            np.zeros((0, 1), dtype=np.int64)
        key_cols = [idx[grid.index(a)] for a in grid_others]
        j_col = idx[-1] if sample_others else np.zeros(idx.shape[1], dtype=np.int64)
        strides = [len(a.values) for a in grid_others] + [n_sample]
        code = np.zeros(idx.shape[1], dtype=np.int64)
        for col, s in zip([*key_cols, j_col], strides, strict=True):
            code = code * s + col
        self._combo_of = code  # lookup order is C order over (grid_others..., j)
        assert len(lookup) == len(combos)

    def _read_point(self, over: Mapping[str, Any]) -> Any:
        try:
            return scenario_from_dict(apply_overrides(self.base, over), self.base_dir)
        except check.ConfigError as exc:
            msg = str(exc)
            # name the axis whose field the reader rejected (else every axis of the point)
            named = [k for k in over if msg.startswith(k + ":") or msg.startswith(k + " ")
                     or msg.startswith(k + ".") or exc.path == k]
            if not named:
                named = [k for k in over if k.split(".")[-1] in msg] or list(over)
            if not named:  # no axis at this point: the base or [fixed] is what is wrong
                raise SweepError(f"base/fixed: {msg}") from None
            desc = ", ".join(f"{k} = {over[k]!r}" for k in named)
            raise SweepError(f"axes.{named[0]}: point {desc}: {msg}") from None

    def scenario_of(self, flat: int) -> tuple[Any, int]:
        """The validated scenario of run ``flat`` (an ``rfpt.experiments.Scenario``, of one
        axis or n joints) and its noise seed."""
        if self._combo_of is None:
            self.validate()
        sc = self._combos[int(self._combo_of[flat])]
        p = self.point(flat)
        return sc, int(p.get(SEED_AXIS, sc.seed))


def _number(name: str, v: Any) -> float:
    with check.raising(SweepError):
        return check.number(f"axes.{name}", v)


def _pair(name: str, key: str, v: Any) -> tuple[float, float]:
    with check.raising(SweepError):
        check.sequence(f"axes.{name}.{key}", v, length=2, what="[start, stop]")
    return _number(f"{name}.{key}", v[0]), _number(f"{name}.{key}", v[1])


def _num(name: str, t: Mapping[str, Any], required: bool = True) -> int:
    if "num" not in t:
        if required:
            raise SweepError(f"axes.{name}.num: missing (how many values)")
        return 0
    with check.raising(SweepError):
        return check.integer(f"axes.{name}.num", t["num"], ge=1, le=MAX_AXIS_VALUES)


def _axis(name: str, spec: Any, position: int, mode: str, samples: int,
          sweep_seed: int) -> Axis:
    if isinstance(spec, list):
        if not spec:
            raise SweepError(f"axes.{name}: empty list of values")
        for v in spec:
            if isinstance(v, dict | list):
                raise SweepError(f"axes.{name}: values must be numbers, strings or booleans, "
                                 f"got {v!r}")
        if len({json.dumps(v) for v in spec}) != len(spec):
            raise SweepError(f"axes.{name}: repeated values in {spec!r}")
        return Axis(name, tuple(spec))
    with check.raising(SweepError):
        check.mapping(f"axes.{name}", spec, what="a list of values or a table (linspace, "
                      "logspace, range, uniform, loguniform, normal, integers)")
    kinds = [k for k in (*DETERMINISTIC_KINDS, *RANDOM_KINDS) if k in spec]
    if len(kinds) != 1:
        raise SweepError(f"axes.{name}: give exactly one of {list(DETERMINISTIC_KINDS)} or "
                         f"{list(RANDOM_KINDS)}, got {sorted(spec)}")
    kind = kinds[0]
    allowed = {kind, "num", "step", "seed"}
    extra = sorted(set(spec) - allowed)
    if extra:
        raise SweepError(f"axes.{name}.{extra[0]}: unknown key (value {spec[extra[0]]!r})")
    if kind == "linspace":
        a, b = _pair(name, kind, spec[kind])
        return Axis(name, tuple(float(v) for v in np.linspace(a, b, _num(name, spec))))
    if kind == "logspace":
        a, b = _pair(name, kind, spec[kind])
        if a <= 0 or b <= 0:
            raise SweepError(f"axes.{name}.logspace: ends must be > 0, got {spec[kind]!r}")
        return Axis(name, tuple(float(v) for v in np.geomspace(a, b, _num(name, spec))))
    if kind == "range":
        a, b = _pair(name, kind, spec[kind])
        step = spec.get("step", 1)
        step = _number(f"{name}.step", step)
        if step == 0:
            raise SweepError(f"axes.{name}.step: must not be 0, got {spec['step']!r}")
        ints = all(isinstance(x, int) for x in (*spec[kind], spec.get("step", 1)))
        span = (b - a) / step
        if not math.isfinite(span) or span > MAX_AXIS_VALUES:
            raise SweepError(f"axes.{name}.range: at most {MAX_AXIS_VALUES} values per axis, "
                             f"got {spec[kind]!r} (step {step:g})")
        n = math.ceil(span)
        if n <= 0:
            raise SweepError(f"axes.{name}.range: empty range {spec[kind]!r} (step {step:g})")
        vals = [int(spec[kind][0]) + i * int(spec.get("step", 1)) for i in range(n)] if ints \
            else [a + i * step for i in range(n)]
        return Axis(name, tuple(vals))
    # random draws
    with check.raising(SweepError):
        seed = check.integer(f"axes.{name}.seed", spec.get("seed", sweep_seed + position),
                             ge=0)
    if mode == "monte_carlo":
        if "num" in spec:
            raise SweepError(f"axes.{name}.num: a random axis of a monte_carlo sweep draws "
                             f"sweep.samples values; remove num (got {spec['num']!r})")
        n = samples
    else:
        n = _num(name, spec)
    lo, hi = _pair(name, kind, spec[kind])
    rng = np.random.default_rng(seed)
    if kind == "normal":
        if hi < 0:
            raise SweepError(f"axes.{name}.normal: std must be >= 0, got {hi!r}")
        vals = rng.normal(lo, hi, n)
    else:
        if not lo < hi:
            raise SweepError(f"axes.{name}.{kind}: empty range {spec[kind]!r} (need low < "
                             f"high)")
        if kind == "uniform":
            vals = rng.uniform(lo, hi, n)
        elif kind == "loguniform":
            if lo <= 0:
                raise SweepError(f"axes.{name}.loguniform: ends must be > 0, got "
                                 f"{spec[kind]!r}")
            vals = np.exp(rng.uniform(math.log(lo), math.log(hi), n))
        else:
            vals = rng.integers(int(lo), int(hi), n)
            return Axis(name, tuple(int(v) for v in vals), random=True)
    return Axis(name, tuple(float(v) for v in vals), random=True)


def sweep_from_dict(doc: Mapping[str, Any], base_dir: Path | None = None,
                    validate: bool = True) -> Sweep:
    """Read a sweep document (parsed TOML); validate every point unless ``validate=False``.

    Raises
    ------
    SweepError
        One line, naming the field or axis and the value.
    """
    with check.raising(SweepError):
        check.mapping("sweep", doc)
    known = {"name", "description", "base", "fixed", "sweep", "axes"}
    for k in doc:
        if k not in known:
            raise SweepError(f"{k}: unknown key (value {doc[k]!r}); known: {sorted(known)}")
    with check.raising(SweepError):
        name = check.string("name", doc.get("name", "sweep"))
    if "base" not in doc:
        raise SweepError("base: missing (a scenario file, a shipped name, or a [base] table)")
    base, found_in = _read_base(doc["base"], base_dir)
    with check.raising(SweepError):
        fixed = check.mapping("fixed", doc.get("fixed", {}), what="a table of dotted paths")
    base = apply_overrides(base, _flatten(fixed))
    with check.raising(SweepError):
        st = check.mapping("sweep", doc.get("sweep", {}))
    for k in st:
        if k not in ("mode", "samples", "seed", "chunk_size", "error_bound"):
            raise SweepError(f"sweep.{k}: unknown key (value {st[k]!r})")
    with check.raising(SweepError):
        mode = check.choice("sweep.mode", st.get("mode", "grid"), MODES)
        samples = st.get("samples", 0 if mode == "grid" else None)
        if mode == "monte_carlo":
            samples = check.integer("sweep.samples", samples, ge=1, le=MAX_AXIS_VALUES)
        seed = check.integer("sweep.seed", st.get("seed", 0), ge=0)
        chunk = check.integer("sweep.chunk_size", st.get("chunk_size", 256), ge=1)
        bound = None if "error_bound" not in st else check.number(
            "sweep.error_bound", st["error_bound"], gt=0.0, finite=False)  # inf: no bound
        axes_doc = check.mapping("axes", doc.get("axes"), nonempty=True, what="an [axes] table")
    if mode == "grid" and "samples" in st:
        raise SweepError(f"sweep.samples: only for mode = \"monte_carlo\", got {samples!r}")
    axes = tuple(_axis(k, v, i, mode, int(samples or 0), seed)
                 for i, (k, v) in enumerate(_flatten_axes(axes_doc).items()))
    if mode == "monte_carlo" and not any(a.random for a in axes):
        raise SweepError("axes: a monte_carlo sweep needs at least one random axis (uniform, "
                         "loguniform, normal, integers)")
    sweep = Sweep(name, base, axes, mode, int(samples or 0), chunk,
                  source=copy.deepcopy(dict(doc)),
                  error_bound=None if bound is None else float(bound), base_dir=found_in)
    size = math.prod(sweep.shape)
    if size > MAX_RUNS:
        raise SweepError(f"axes: at most {MAX_RUNS} runs per sweep, got {size} (shape "
                         f"{sweep.shape})")
    combos = math.prod(len(a.values) for a in sweep.grid_axes if not a.is_seed) * \
        (sweep.samples if any(not a.is_seed for a in sweep.sample_axes) else 1)
    if combos > MAX_COMBINATIONS:
        raise SweepError(f"axes: at most {MAX_COMBINATIONS} distinct scenario combinations "
                         f"(non-seed axes) per sweep, got {combos}; split the sweep")
    if validate:
        sweep.validate()
    return sweep


def _flatten(t: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in t.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def _flatten_axes(t: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Axis tables may be nested (``[axes.controller] tau = [...]``) or dotted keys."""
    out: dict[str, Any] = {}
    markers = {*DETERMINISTIC_KINDS, *RANDOM_KINDS}
    for k, v in t.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and not (markers & set(v)):
            out.update(_flatten_axes(v, key + "."))
        else:
            out[key] = v
    return out


def _read_base(base: Any, base_dir: Path | None) -> tuple[dict[str, Any], Path | None]:
    """The base scenario document and the folder its relative file names are read from."""
    if isinstance(base, dict):
        return resolve_paths(copy.deepcopy(base), base_dir), base_dir
    if not isinstance(base, str):
        raise SweepError("base", "a scenario path, a shipped name or a table", base)
    candidates = [Path(base)]
    if base_dir is not None and not Path(base).is_absolute():
        candidates.insert(0, base_dir / base)
    stem = f"{Path(base).name.removesuffix('.toml')}.toml"
    candidates.append(SCENARIO_DIR / stem)
    for p in candidates:
        if p.is_file():
            try:
                doc = check.read_toml(p, "base", SweepError)
            except SweepError as exc:
                raise SweepError(f"base: {exc}") from None
            return resolve_paths(doc, p.parent), p.parent
    raise SweepError(f"base: scenario not found: {base!r}")


def load_sweep(path: str | Path, validate: bool = True) -> Sweep:
    """Read and validate a sweep TOML file (see the module docstring for the format)."""
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"sweep file not found: {str(path)!r}")
    doc = check.read_toml(p, "sweep", SweepError)
    return sweep_from_dict(doc, base_dir=p.parent, validate=validate)
