"""pytest-xdist workers compile each of rfpt's numba functions once between them
(``rfpt._jit_cache.share_compiles``, as rfpt's own tuning and Dask workers do): the workers of
one run share numba's disk cache, but numba looks into it only before it starts compiling, so
two workers needing the same loop at the same time would both compile it (the closed loop's
``_cycles`` is a minute of CPU cold).  Installed in each xdist worker by tests/conftest.py."""

from __future__ import annotations


def install() -> None:
    """``share_compiles`` in this worker."""
    from rfpt._jit_cache import share_compiles

    share_compiles()
