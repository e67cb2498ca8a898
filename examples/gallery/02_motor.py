"""# The DC motor of §4.2 in simulation

The quasi model-free RFPT controller (eq. 33: the model is the identity, in PWM counts) on a
simulated DC motor with a quadrature encoder (8384 counts per revolution) and the PWM mapping of
eq. 34. The trajectory starts gently from rest with a quintic ramp.
"""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

import rfpt

sc = rfpt.load_scenario("motor_double_compartment")
res = sc.simulate()
m = res.metrics()
print(f"{sc.name}: {len(res.t)} cycles of {sc.controller.dt * 1e3:g} ms")
print(f"max |e| {m.max_error:.4g} rad, steady-state max |e| {m.steady_state_max_error:.4g} rad, "
      f"RMS {m.rms_error:.3g} rad, diverged: {m.diverged}")
print(f"largest PWM duty: {abs(res.u_applied).max():.0f} of {sc.actuator.pwm_max:g}")

fig, axes = plt.subplots(3, 1, figsize=(8, 6), sharex=True)
axes[0].plot(res.t, res.q_nominal, "k", lw=1, label="nominal")
axes[0].plot(res.t, res.q, lw=0.8, label="shaft angle")
axes[0].set_ylabel("q [rad]")
axes[0].legend(loc="upper right")
axes[1].plot(res.t, res.error * 1e3, lw=0.7)
axes[1].set_ylabel("e [mrad]")
axes[2].plot(res.t, res.u_applied, lw=0.5)
axes[2].set_ylabel("PWM duty")
axes[2].set_xlabel("t [s]")
fig.tight_layout()
fig.savefig("motor_tracking.png", dpi=90)
