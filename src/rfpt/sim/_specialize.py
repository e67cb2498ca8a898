"""The closed loop specialized for a plant: the built-in one, or a generated copy.

:mod:`rfpt.sim._kernel` reaches the plant through one marked import line (the plant hook).  For
a user plant this module writes a copy of that file with the hook replaced by the plant's own
``plant_derivative`` / ``plant_advance`` into rfpt's cache folder, imports it and returns it.
numba compiles the copy like any other module, with ``cache=True``: the compiled loop is stored
on disk next to rfpt's own, keyed on the file, so a second process (a sweep worker, a Dask
worker, the next session) loads it instead of compiling.  The file name hashes the template,
the hook and the user's function (its code and its source file), so an edit of either makes a
new copy, never a stale one.

* compiled right-hand side: the user's function compiled with numba, RK4 on arrays with the
  scratch the loop hands in; no Python call per step;
* Python right-hand side and stepper plants: one shared copy whose hook calls the active plant
  in numba object mode (:mod:`rfpt.plants._pyplant`).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import tempfile
from pathlib import Path
from types import ModuleType
from typing import Any

from ..plants._user import (
    FORM_IN_PLACE,
    PLANT_COMPILED,
    PLANT_PYTHON,
    PLANT_STEPPER,
    CompiledRhs,
)

HOOK = "from rfpt.plants._dispatch import plant_advance, plant_derivative  # rfpt:plant-hook"
"""The line of :mod:`rfpt.sim._kernel` that a specialized copy replaces."""

_FUNCTIONS: dict[str, Any] = {}
_MODULES: dict[str, ModuleType] = {}

_COMPILED_HOOK = '''
from numba import njit as _njit

from rfpt.sim._specialize import registered_function as _registered_function

_rhs = _njit(error_model="numpy", inline="always")(_registered_function({key!r}))


@_njit(cache=True, error_model="numpy", inline="always")
def plant_derivative(plant_kind, plant_p, x, u, t, dx):
    """Derivative of the user's plant into ``dx`` ({form} form)."""
{derivative_body}


@_njit(cache=True, error_model="numpy")
def plant_advance(plant_kind, plant_p, x, u, t, h, n_steps, work):
    """``n_steps`` classical RK4 steps of ``h`` with ``u`` held; ``work``: 5 x n scratch."""
    n = {n_state}  # the state's length, a constant here: the loops below unroll
    k1 = work[0]
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    xt = work[4]
    hh = 0.5 * h
    for j in range(n_steps):
        tj = t + j * h
        plant_derivative(plant_kind, plant_p, x, u, tj, k1)
        for i in range(n):
            xt[i] = x[i] + hh * k1[i]
        plant_derivative(plant_kind, plant_p, xt, u, tj + hh, k2)
        for i in range(n):
            xt[i] = x[i] + hh * k2[i]
        plant_derivative(plant_kind, plant_p, xt, u, tj + hh, k3)
        for i in range(n):
            xt[i] = x[i] + h * k3[i]
        plant_derivative(plant_kind, plant_p, xt, u, tj + h, k4)
        for i in range(n):
            x[i] = x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
'''

_IN_PLACE_BODY = "    _rhs(t, x, u, plant_p, dx)"
_RETURNING_BODY = """    d = _rhs(t, x, u, plant_p)
    for i in range({n_state}):
        dx[i] = d[i]"""

_PYTHON_HOOK = "from rfpt.plants._pyplant import plant_advance, plant_derivative\n"


def registered_function(key: str) -> Any:
    """The user function a generated module compiles (registered before its import)."""
    return _FUNCTIONS[key]


def _template() -> str:
    from . import _kernel

    text = Path(_kernel.__file__).read_text()
    if HOOK not in text:  # pragma: no cover -- guards an edit of the template
        raise RuntimeError("rfpt.sim._kernel lost its plant hook line")
    return text


def generated_dir() -> Path:
    """Folder of the generated loops: inside numba's cache folder (rfpt's, keyed on its
    sources), else a temporary folder."""
    import numba

    base = numba.config.CACHE_DIR or os.environ.get("NUMBA_CACHE_DIR") or \
        os.path.join(tempfile.gettempdir(), "rfpt-cache")
    folder = Path(base) / "rfpt_generated"
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def _load(name: str, text: str) -> ModuleType:
    if name in _MODULES:
        return _MODULES[name]
    path = generated_dir() / f"{name}.py"
    if not path.exists() or path.read_text() != text:
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text)
        os.replace(tmp, path)  # atomic: concurrent workers write the same text
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    _MODULES[name] = module
    return module


def _specialized(hook: str, tag: str) -> ModuleType:
    text = _template().replace(HOOK, hook)
    digest = hashlib.sha1(text.encode()).hexdigest()[:16]
    return _load(f"rfpt_loop_{tag}_{digest}", text)


def compiled_kernel(impl: CompiledRhs) -> ModuleType:
    """The closed loop (``closed_loop``, ``batch_closed_loop``) compiled for ``impl``."""
    key = impl.key()
    _FUNCTIONS[key] = impl.func
    body = _IN_PLACE_BODY if impl.form == FORM_IN_PLACE else _RETURNING_BODY
    hook = _COMPILED_HOOK.format(key=key, form=impl.form, n_state=impl.n_state,
                                 derivative_body=body.format(n_state=impl.n_state))
    return _specialized(hook, "user")


def python_kernel() -> ModuleType:
    """The closed loop whose plant hook calls the active Python plant (object mode)."""
    return _specialized(_PYTHON_HOOK, "python")


def kernel_for(kind: int, impl: Any) -> ModuleType:
    """The module holding the closed loop for a plant of ``kind`` implemented by ``impl``
    (built-in plants: the shipped :mod:`rfpt.sim._kernel`)."""
    if kind == PLANT_COMPILED:
        return compiled_kernel(impl)
    if kind in (PLANT_PYTHON, PLANT_STEPPER):
        return python_kernel()
    from . import _kernel

    return _kernel


def runs_in_python(kind: int) -> bool:
    """True for plants called in Python: their runs go one by one, not in the batch kernel."""
    return kind in (PLANT_PYTHON, PLANT_STEPPER)


def run_closed_loop(kind: int, impl: Any, plant_p: Any, x: Any, *rest: Any) -> None:
    """Call the ``closed_loop`` made for the plant with the loop's arguments after ``x``
    (:func:`rfpt.sim._kernel.closed_loop`); a Python plant is started and activated first."""
    module = kernel_for(kind, impl)
    if runs_in_python(kind):
        from ..plants._pyplant import activate

        impl.start(x, plant_p)
        activate(impl)
        try:
            module.closed_loop(kind, plant_p, x, *rest)
        finally:
            activate(None)
    else:
        module.closed_loop(kind, plant_p, x, *rest)
