"""# Two real arms: the UR5 and the Panda of example-robot-data

The shipped scenarios `ur5_waypoints` and `panda_waypoints` (docs/robots.md §5): MuJoCo
simulates each arm from its URDF (meshes resolved; the Panda's fingers locked, 7 joints), RFPT
runs on a perturbed Pinocchio model of it, along a ruckig waypoint motion, with σ = 1e−4 rad of
sensor noise and the URDF's effort limits. The per-joint Λ, τ, τ_acc and the variant are the
ones `rfpt setup` picks. CTC runs beside it with the same model and Λ. The first 3 s are shown
here (the full 10 s runs are measured in docs/robots.md): the torque each joint needs against
its limit, and the tracking error.
"""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from rfpt.calibrate._setup import saturated_share
from rfpt.experiments import load_scenario, scenario_from_dict

DURATION = 3.0  # s (short: the gallery runs at every docs build)

fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
for col, name in enumerate(("ur5_waypoints", "panda_waypoints")):
    sc = load_scenario(name)
    doc = dict(sc.source)
    c = doc["controller"]
    doc["controller"] = {"kind": "ctc", **{k: c[k] for k in ("lambda", "order", "dt", "model")}}
    ctc_sc = scenario_from_dict(doc, sc.base_dir)
    rfpt, ctc = sc.simulate(duration=DURATION), ctc_sc.simulate(duration=DURATION)
    limit = np.array(doc["plant"]["torque_limit"])
    share = np.sqrt(np.mean(rfpt.u_applied ** 2, axis=0)) / limit
    print(f"{name}: {sc.n_joints} joints, variant {c['variant']}, lambda {c['lambda']}")
    print(f"  RMS torque / limit per joint: {np.array2string(share, precision=3)}; "
          f"saturated cycles: RFPT {saturated_share(rfpt.u_command, limit):.1%}, "
          f"CTC {saturated_share(ctc.u_command, limit):.1%}")
    print(f"  max |e| over the last half [rad]: RFPT "
          f"{np.array2string(rfpt.steady_state_max_error, precision=6)}")
    print(f"                              CTC  "
          f"{np.array2string(ctc.steady_state_max_error, precision=6)}")
    t = rfpt.t
    ax = axes[0, col]
    for j in range(sc.n_joints):
        ax.plot(t, rfpt.u_applied[:, j] / limit[j], lw=0.5, label=f"joint {j + 1}")
    ax.axhline(0.3, color="k", lw=0.6, ls=":")
    ax.axhline(-0.3, color="k", lw=0.6, ls=":")
    ax.set(title=f"{name}: RFPT torque / effort limit", ylim=(-1.0, 1.0))
    ax.legend(fontsize=6, ncol=4, loc="lower left")
    ax = axes[1, col]
    ax.semilogy(t, np.max(np.abs(ctc.error), axis=1), lw=0.6, color="tab:red",
                label="CTC, worst joint")
    ax.semilogy(t, np.max(np.abs(rfpt.error), axis=1), lw=0.6, color="tab:blue",
                label="RFPT, worst joint")
    ax.set(xlabel="time [s]", ylabel="|e| [rad]", title="tracking error")
    ax.legend(fontsize=7)
fig.tight_layout()
fig.savefig("robot_arms.png", dpi=110)
