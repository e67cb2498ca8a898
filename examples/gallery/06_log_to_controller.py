"""# From a log to a tuned controller

A measured run in, an identified scenario out: the shipped spring-loaded DC motor with timing
effects (encoder, 8-bit PWM, timer jitter, latencies, missed cycles) stands in for the real
motor; its run is logged to CSV the way `rfpt run` writes it. `rfpt log inspect` shows what
the log holds, `rfpt identify` fits the DC motor's equations to it (least squares on filtered
signals, the datasheet's electrical constants known) together with the sensor noise, the
cycle timing and the transport delay, and writes `identified.toml`, a scenario for `rfpt run`
and `rfpt tune` (docs/logs.md).
"""

import json
import math
import shutil
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

from rfpt.cli import main
from rfpt.experiments import load_scenario
from rfpt.plants._motor import MP_COULOMB, MP_INERTIA, MP_SPRING, MP_VISCOUS

truth = load_scenario("motor_double_compartment_spring_jitter")
truth.simulate().save("motor_run.csv")  # the "measured" run

main(["log", "inspect", "motor_run.csv"])
main(["identify", "motor_run.csv", "--model", "dc_motor", "--scenario", truth.name,
      "--out", "identified"])
doc = json.loads(Path("identified/identification.json").read_text())
p = truth.plant.params
print("\nparameter          true        identified   standard error")
for name, idx in (("inertia", MP_INERTIA), ("viscous_friction", MP_VISCOUS),
                  ("coulomb_friction", MP_COULOMB), ("spring_stiffness", MP_SPRING)):
    v = doc["parameters"][name]
    print(f"{name:18s} {p[idx]:.6g}  {v['value']:.6g}  {v['se']:.2g}")
tm = doc["timing"]
print(f"jitter sigma: true {truth.timing.jitter_scale / math.sqrt(3):.3g} s, identified "
      f"{tm['jitter_sigma']:.3g} s ({tm['timing']['jitter']}, {tm['timing']['jitter_model']})")
print(f"transport delay {doc['transport_delay'] * 1e3:.3g} ms, held-out NRMSE "
      f"{doc['holdout']['nrmse']:.3g}")
print("\nidentified.toml, [plant] and [controller.model]:")
text = Path("identified/identified.toml").read_text()
print(text[text.index("[plant]"):text.index("[controller]")].strip())
print(text[text.index("[controller.model]"):text.index("[controller.guards]")].strip())
shutil.copy("identified/fit.png", "identify_fit.png")

