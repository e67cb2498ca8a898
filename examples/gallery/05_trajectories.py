"""# Trajectories for n joints

The reference kinds of `rfpt.trajectories` (docs/trajectories.md), each evaluated by the same
compiled `reference_at` the loop calls: a jerk-limited ruckig motion through waypoints
(stopping, and passing the intermediate ones), a toppra path under velocity and acceleration
limits (the same waypoints; its acceleration is bang-bang and chatters where the velocity
limit takes over, within the limits), and a recorded, noisy reference smoothed by the cutoff
rule (gain 1/2 at 5 Hz; natural ends: zero acceleration at the first and last sample). The
limits check names the joint, the time and the limit of the first violation.
"""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from rfpt.trajectories import JointPath, Samples, TrajectoryLimitError, Waypoints, check_limits

points = [[0.0, 0.0], [0.8, 0.4], [1.2, 1.0], [0.3, 0.6]]
v_max, a_max, j_max = [1.0, 0.8], [2.0, 2.0], [10.0, 10.0]
refs = {"waypoints, stop": Waypoints(points, v_max, a_max, j_max),
        "waypoints, pass": Waypoints(points, v_max, a_max, j_max, mode="pass"),
        "path (toppra)": JointPath(points, v_max, a_max)}
for name, ref in refs.items():
    print(f"{name}: {ref.duration:.3f} s, {ref.breakpoints.size - 1} pieces of degree "
          f"{ref.order - 1}, continuity C{ref.continuity}")

fig, axes = plt.subplots(3, 2, figsize=(9, 6.5), sharex="col")
for col, j in enumerate(range(2)):
    for name, ref in refs.items():
        t = np.linspace(0.0, ref.duration + 0.3, 1500)
        q, dq, ddq = ref.sample(t)
        for row, y in enumerate((q, dq, ddq)):
            axes[row, col].plot(t, y[:, j], lw=1, label=name)
    axes[0, col].set_title(f"joint {j}")
    axes[1, col].axhline(v_max[j], color="k", lw=0.5, ls=":")
    axes[1, col].axhline(-v_max[j], color="k", lw=0.5, ls=":")
    axes[2, col].axhline(a_max[j], color="k", lw=0.5, ls=":")
    axes[2, col].axhline(-a_max[j], color="k", lw=0.5, ls=":")
    axes[2, col].set_xlabel("t [s]")
axes[0, 0].set_ylabel("q [rad]")
axes[1, 0].set_ylabel("dq [rad/s]")
axes[2, 0].set_ylabel("ddq [rad/s²]")
axes[0, 0].legend(fontsize=7)
fig.tight_layout()
fig.savefig("trajectories_kinds.png", dpi=90)

# a recorded reference: 1 kHz samples of two joints with 1e-4 rad noise
rng = np.random.default_rng(0)
t = np.arange(3000) * 1e-3
truth = np.c_[np.sin(2.0 * t), 0.5 * np.cos(3.0 * t)]
rec = Samples(t, truth + 1e-4 * rng.standard_normal(truth.shape), cutoff=5.0)
q, dq, ddq = rec.sample(t)  # at t[-1] = duration on, the last position is held at rest
inner = slice(300, -300)
print(f"samples: velocity error {np.abs(dq[inner, 0] - 2 * np.cos(2 * t[inner])).max():.2e} "
      f"rad/s, acceleration error {np.abs(ddq[inner, 0] + 4 * np.sin(2 * t[inner])).max():.2e} "
      f"rad/s² (away from the natural ends)")
fig, axes = plt.subplots(2, 1, figsize=(8, 4.5), sharex=True)
raw_dq = np.gradient(truth[:, 0] + 1e-4 * rng.standard_normal(t.size), t)
axes[0].plot(t, raw_dq, lw=0.4, color="0.7", label="finite differences of the samples")
axes[0].plot(t[:-1], dq[:-1, 0], lw=1, label="smoothing spline (cutoff 5 Hz)")
axes[0].set_ylabel("dq [rad/s]")
axes[0].legend(fontsize=7)
axes[1].plot(t[:-1], ddq[:-1, 0], lw=1, label="smoothing spline (natural ends)")
axes[1].plot(t, -4 * np.sin(2 * t), "k--", lw=0.8, label="true")
axes[1].set_ylabel("ddq [rad/s²]")
axes[1].set_xlabel("t [s]")
axes[1].legend(fontsize=7)
fig.tight_layout()
fig.savefig("trajectories_samples.png", dpi=90)

try:
    check_limits(refs["waypoints, pass"], lower=[-1.0, -1.0], upper=[1.5, 0.9], velocity=2.0,
                 joint_names=["shoulder", "elbow"])
except TrajectoryLimitError as err:
    print(f"limits: {err}")
