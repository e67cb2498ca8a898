"""# The paper's van der Pol case (§4.1)

The van der Pol oscillator of eq. 31 with the paper's true and approximate parameters (Table 1),
tracked with position noise σ = 5·10⁻⁴ m by the formerly used treatment (`exact_delay`: the raw
signals, the pair one cycle old) and by the paper's double compartment model. The shipped
scenarios hold every number; this script only runs them and compares.
"""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

import rfpt

runs = {}
for name in ("vdp_exact_delay_noisy", "vdp_double_compartment_noisy"):
    sc = rfpt.load_scenario(name)
    runs[sc.controller.variant] = res = sc.simulate()
    m = res.metrics()
    print(f"{sc.controller.variant:20s} max |e| {m.max_error:.4f} m, steady-state max |e| "
          f"{m.steady_state_max_error:.4f} m, control total variation "
          f"{m.control_total_variation:.3g} N")

fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
for variant, res in runs.items():
    axes[0].plot(res.t, res.error, lw=0.7, label=variant)
    axes[1].plot(res.t, res.u_applied, lw=0.4, label=variant)
axes[0].set_ylabel("e = q_N - q [m]")
axes[0].set_ylim(-0.1, 0.1)
axes[1].set_ylabel("u [N]")
axes[1].set_xlabel("t [s]")
axes[0].legend(loc="upper right")
fig.tight_layout()
fig.savefig("vdp_error_and_input.png", dpi=90)
