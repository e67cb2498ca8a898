"""A co-simulation Functional Mock-up Unit (FMI 2 or FMI 3) as a stepper plant, via fmpy.

Each control period the loop sets the held command on the FMU's input and calls ``doStep``
over the period; the FMU integrates itself (with its own solver).  The outputs named first and
second are the position and the velocity; a third output, if named, is the acceleration
(otherwise the loop takes the change of velocity over the period).  Parameters are set before
each run's initialization, from the plant's parameter array, so a sweep can vary them.

Before anything is loaded, every named variable is checked against the model description
(``ROLES``): its causality, its type (a scalar ``Real``/``Float64``) and its size; the FMU
must offer co-simulation and carry a binary for this platform.  Each mismatch is a one-line
error naming the field and the variable.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from .._validate import ConfigError

_EXTRACTED: dict[tuple[str, int], tuple[Any, str]] = {}
"""Model description and unzipped folder of each FMU file this process loaded."""

REAL_TYPES = ("Real", "Float64")
"""The variable types the loop exchanges (FMI 2, FMI 3): a scalar 64-bit real."""

ROLES = {
    "plant.inputs": ("input",),
    "plant.outputs": ("output", "local"),
    "plant.params": ("parameter",),
}
"""The causalities each named variable may have: the command drives an input; the position,
velocity (and acceleration) are read from outputs (or locals, which FMI lets a master read);
the parameters are set before initialization (``fixed`` or ``tunable``)."""


def check_variable(field: str, var: Any) -> None:
    """One named variable against ``ROLES`` and ``REAL_TYPES``; a one-line
    ``ConfigError`` naming ``field`` and the variable otherwise."""
    name = var.name
    if var.causality not in ROLES[field]:
        want = " or ".join(ROLES[field])
        article = "an" if var.causality[:1] in "aeiou" else "a"
        raise ConfigError(field, f"variables of causality {want} ({name!r} is {article} "
                          f"{var.causality} of variability {var.variability})", name)
    if field == "plant.params" and var.variability not in ("fixed", "tunable"):
        raise ConfigError(field, f"fixed or tunable parameters ({name!r} has variability "
                          f"{var.variability})", name)
    if var.type not in REAL_TYPES:
        raise ConfigError(field, f"Real (FMI 2) or Float64 (FMI 3) variables ({name!r} is "
                          f"{var.type})", name)
    dims = getattr(var, "dimensions", None) or []
    if dims:
        raise ConfigError(field, f"scalar variables ({name!r} is an array of "
                          f"{len(dims)} dimension{'s' if len(dims) > 1 else ''})", name)


def _interfaces(md: Any) -> str:
    have = [label for attr, label in (("modelExchange", "model exchange"),
                                      ("coSimulation", "co-simulation"),
                                      ("scheduledExecution", "scheduled execution (clocks)"))
            if getattr(md, attr, None) is not None]
    return " and ".join(have) or "no interface"


def _binary(path: str, md: Any) -> str | None:
    """The FMU's shared library for this platform (its name in the zip), or None."""
    import zipfile

    import fmpy

    folder = fmpy.platform if md.fmiVersion == "2.0" else fmpy.platform_tuple
    name = f"binaries/{folder}/{md.coSimulation.modelIdentifier}{fmpy.sharedLibraryExtension}"
    with zipfile.ZipFile(path) as z:
        return name if name in z.namelist() else None


def _names(path: str, value: Any, counts: tuple[int, ...]) -> tuple[str, ...]:
    items = [value] if isinstance(value, str) else value
    if not isinstance(items, list | tuple) or not all(isinstance(v, str) for v in items) \
            or len(items) not in counts:
        need = " or ".join(str(c) for c in counts)
        raise ConfigError(path, f"a list of {need} variable names", value)
    return tuple(items)


class FmuStepper:
    """A co-simulation FMU behind the ``rfpt.plants.Stepper`` protocol.

    Parameters
    ----------
    path : path-like
        The ``.fmu`` file.
    inputs : str or [str]
        The input variable driven by the command.
    outputs : [str]
        Position and velocity variables, optionally the acceleration variable third.
    parameters : dict
        Variable name -> value set before initialization (the plant's ``params``, in order).
    """

    def __init__(self, path: str | os.PathLike[str], *, inputs: Any, outputs: Any,
                 parameters: dict[str, float]) -> None:
        from fmpy import read_model_description

        self.path = str(Path(path).resolve())
        if not Path(self.path).is_file():
            raise ConfigError("plant.path", "an existing .fmu file", str(path))
        try:
            md = read_model_description(self.path)
        except Exception as exc:  # noqa: BLE001 -- fmpy's errors vary: one line here
            raise ConfigError("plant.path", f"a readable FMU ({type(exc).__name__}: "
                              f"{str(exc).strip().splitlines()[0] if str(exc) else ''})",
                              str(path)) from None
        if md.fmiVersion not in ("2.0", "3.0"):
            raise ConfigError("plant.path", "an FMI 2.0 or 3.0 FMU", md.fmiVersion)
        if md.coSimulation is None:
            raise ConfigError("plant.path", f"a co-simulation FMU (this one offers "
                              f"{_interfaces(md)} only)", str(path))
        if _binary(self.path, md) is None:
            import fmpy

            folder = fmpy.platform if md.fmiVersion == "2.0" else fmpy.platform_tuple
            raise ConfigError("plant.path", f"an FMU with a binary for this platform "
                              f"(binaries/{folder}/{md.coSimulation.modelIdentifier}"
                              f"{fmpy.sharedLibraryExtension} is missing; rebuild it from its "
                              f"sources)", str(path))
        self.fmi_version = md.fmiVersion
        self.model_name = md.modelName
        refs = {v.name: v for v in md.modelVariables}
        self.inputs = _names("plant.inputs", inputs, (1,))
        self.outputs = _names("plant.outputs", outputs, (2, 3))
        self.parameter_names = tuple(parameters)
        for field, names in (("plant.inputs", self.inputs), ("plant.outputs", self.outputs),
                             ("plant.params", self.parameter_names)):
            for n in names:
                if n not in refs:
                    raise ConfigError(field, f"variables of the FMU (it has "
                                      f"{sorted(refs)[:12]})", n)
                check_variable(field, refs[n])
        self._vr_in = [refs[n].valueReference for n in self.inputs]
        self._vr_out = [refs[n].valueReference for n in self.outputs]
        self._vr_par = [refs[n].valueReference for n in self.parameter_names]
        self._mtime = os.stat(self.path).st_mtime_ns
        self._fmu: Any = None
        self._initialized = False
        self._t = 0.0

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_fmu"] = None  # a loaded library does not pickle: a worker loads its own
        state["_initialized"] = False
        return state

    def key(self) -> str:
        """Identifies the FMU and its wiring (runs of the same FMU share a batch)."""
        return f"fmu-{self.path}-{self._mtime}-{self.inputs}-{self.outputs}-" \
            f"{self.parameter_names}"

    def _instance(self) -> Any:
        if self._fmu is None:
            from fmpy import extract, instantiate_fmu, read_model_description

            key = (self.path, self._mtime)
            if key not in _EXTRACTED:  # once per FMU file and process (sweeps make many)
                _EXTRACTED[key] = (read_model_description(self.path), extract(self.path))
            md, unzipdir = _EXTRACTED[key]
            self._fmu = instantiate_fmu(unzipdir, md, fmi_type="CoSimulation")
            self._initialized = False
        return self._fmu

    def _set(self, vrs: list[int], values: Any) -> None:
        fmu = self._instance()
        vals = [float(v) for v in values]
        if self.fmi_version == "3.0":
            fmu.setFloat64(vrs, vals)
        else:
            fmu.setReal(vrs, vals)

    def _get(self, vrs: list[int]) -> list[float]:
        fmu = self._instance()
        return list(fmu.getFloat64(vrs) if self.fmi_version == "3.0" else fmu.getReal(vrs))

    def reset(self, x0: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Reset and initialize the FMU with parameters ``p`` (``x0`` is ignored: an FMU's
        initial state is its own, set through its parameters); returns its state."""
        fmu = self._instance()
        if self._initialized:
            fmu.reset()
        if self.fmi_version == "2.0":
            fmu.setupExperiment(startTime=0.0)
        if self._vr_par:
            self._set(self._vr_par, p)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        self._initialized = True
        self._t = 0.0
        return self.state()

    def state(self) -> np.ndarray:
        """Position and velocity outputs."""
        return np.array(self._get(self._vr_out[:2]), dtype=float)

    def initial_state(self, p: np.ndarray) -> np.ndarray:
        """The state the FMU starts from with parameters ``p``."""
        return self.reset(np.zeros(2), p)

    def advance(self, t: float, length: float, u: float) -> np.ndarray:
        """Hold ``u`` on the input and step the FMU over ``length`` [s]."""
        self._set(self._vr_in, [u])
        out = self._instance().doStep(self._t, length)
        terminate = bool(out[1]) if isinstance(out, tuple) else False
        self._t += length
        if terminate:
            raise RuntimeError(f"FMU {self.model_name}: terminated at t = {self._t:g} s")
        return self.state()

    def acceleration(self) -> float:
        """The acceleration output, or NaN when none was named (see ``StepperPlant``)."""
        if len(self._vr_out) < 3:
            return float("nan")
        return self._get(self._vr_out[2:3])[0]
