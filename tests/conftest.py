"""Shared test settings.

Hypothesis's per-example deadline (200 ms) is off for the whole suite: the first example of a
property test may compile numba code, and on a loaded 2-core machine (CI, or the suite
running beside other work) a compiled example can take longer than the deadline without
being wrong.  Speed targets live in benchmarks/run.py, not in the tests.
"""

from hypothesis import settings

settings.register_profile("rfpt", deadline=None)
settings.load_profile("rfpt")
