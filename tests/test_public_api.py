"""The curated public API: documented names only, compiled internals kept out of __all__."""

from __future__ import annotations

import inspect

import pytest

import rfpt

PACKAGES = ("rfpt", "rfpt.sim", "rfpt.plants")


def _doc(obj) -> str:
    doc = inspect.getdoc(obj) or ""
    if inspect.isclass(obj) and doc.startswith(f"{obj.__name__}("):
        return ""  # a dataclass's generated signature is no docstring
    return doc.strip()


@pytest.mark.parametrize("name", [n for n in rfpt.__all__ if not n.startswith("__")])
def test_every_public_name_has_a_docstring(name):
    assert _doc(getattr(rfpt, name)), f"rfpt.{name} has no docstring"


def test_public_lists_name_no_compiled_internals():
    import importlib

    internals = {"closed_loop", "batch_closed_loop", "N_LOG", "N_METRICS", "N_TIMING",
                 "plant_derivative", "rk4_step", "rk4_steps", "inverse_model_at", "measure",
                 "saturate", "nominal", "MAX_PLANT_STATE"}
    for pkg in PACKAGES:
        mod = importlib.import_module(pkg)
        assert not internals & set(mod.__all__), (pkg, internals & set(mod.__all__))
        for n in mod.__all__:
            assert hasattr(mod, n), f"{pkg}.{n} listed but missing"
    # the batch engine is public at the top level; the internals stay importable privately
    assert rfpt.simulate_batch is rfpt.sim.simulate_batch and "RunSpec" in rfpt.__all__
    from rfpt.sim._kernel import closed_loop  # noqa: F401
