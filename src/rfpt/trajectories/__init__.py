"""Reference trajectories for 1..n joints: one packed array per trajectory, evaluated in the
compiled loop by ``reference_at`` (docs/trajectories.md).

Kinds: ``sine``, ``smooth_sine`` (``Sine``), ``cosine`` (``Cosine``), and as piecewise
polynomials ``waypoints`` (``Waypoints``, ruckig), ``path`` (``JointPath``, toppra), ``spline``
(``Spline``, scipy), ``samples`` (``Samples``, a recorded reference smoothed); ``python``
(``PythonReference``, a callable, not compiled).  Every one has ``n_joints``, ``duration``,
``pack()``, ``sample(t)`` and ``check_limits``; ``trajectory_from_table`` reads the
``[trajectory]`` table of a scenario file.

This package sits below the controllers, plants and loops: it imports none of them.
"""

from ._base import Cosine, PiecewisePolynomial, PythonReference, Reference, Sine
from ._limits import TrajectoryLimitError, check_limits
from ._packed import reference_at, reference_scalar
from ._ruckig import Waypoints
from ._splines import Samples, Spline
from ._toml import trajectory_from_table
from ._toppra import JointPath

__all__ = ["Cosine", "JointPath", "PiecewisePolynomial", "PythonReference", "Reference",
           "Samples", "Sine", "Spline", "TrajectoryLimitError", "Waypoints", "check_limits",
           "reference_at", "reference_scalar", "trajectory_from_table"]
