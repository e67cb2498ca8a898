"""``rfpt pil ... --set NAME=VALUE@CYCLE`` (docs/pil.md §7): parameter updates over the real
link to the C controller on QEMU, checked and applied bumplessly by the target, or refused
without stopping the run."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from rfpt import simulate
from rfpt.cli import main as cli_main
from rfpt.experiments import load_scenario

HAVE_QEMU = shutil.which("arm-none-eabi-gcc") is not None and \
    shutil.which("qemu-system-arm") is not None
NEEDS_QEMU = pytest.mark.skipif(not HAVE_QEMU, reason="arm-none-eabi-gcc or qemu-system-arm "
                                                      "absent")
VDP = "vdp_double_compartment_noisy"
CYCLES, AT_LAMBDA, AT_ORDER = 800, 300, 500


@NEEDS_QEMU
def test_set_lambda_applies_from_its_cycle_and_order_99_is_refused(tmp_path):
    assert cli_main(["pil", VDP, "--out", str(tmp_path), "--cycles", str(CYCLES), "--set",
                     f"lambda=12@{AT_LAMBDA}", "--set", f"order=99@{AT_ORDER}"]) == 0
    s = json.loads((tmp_path / "pil.json").read_text())
    assert s["cycles"] == CYCLES and s["frames_lost"] == 0 and not s["stopped"]
    lam, order = s["parameter_updates"]
    assert lam["accepted"] is True and lam["applied_at"] == AT_LAMBDA
    assert len(lam["packed"]) == 3  # the three gains of eq. 14 (order 3), in one frame
    assert order["accepted"] is False and order["applied_at"] is None
    assert "refused by the target" in order["reason"] and order["sent_at"] == [AT_ORDER]
    # the whole run equals the Python loop with Controller.update(lambda_=12) at cycle 300
    # (and nothing at 500: the refused update left the output unchanged), bit for bit
    assert s["commands_bit_equal"] is True
    assert s["max_abs_command_deviation_vs_reference"] == 0.0
    assert s["max_abs_deviation_vs_simulation"] == 0.0
    # against the run without updates: equal before cycle 300, different from it on
    series = np.genfromtxt(tmp_path / f"{VDP}.csv", delimiter=",", names=True)
    sc = load_scenario(VDP)
    plain = simulate(sc.plant, sc.controller, sc.trajectory, CYCLES * sc.controller.dt,
                     sensor=sc.sensor, actuator=sc.actuator, seed=sc.seed,
                     substeps=sc.substeps)
    u, u0 = series["u_command"], plain.u_command
    assert np.array_equal(u[:AT_LAMBDA], u0[:AT_LAMBDA])
    assert u[AT_LAMBDA] != u0[AT_LAMBDA]
    assert np.max(np.abs(u[AT_LAMBDA:] - u0[AT_LAMBDA:])) > 0


def test_set_errors_are_one_line_before_anything_is_built(tmp_path, capsys):
    for bad, field in (("lambda12", "pil.set"), ("lambda=abc@3", "pil.set.lambda"),
                       ("nonsense=1@3", "pil.set.nonsense")):
        assert cli_main(["pil", VDP, "--out", str(tmp_path), "--set", bad]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith(f"rfpt: error: {field}") and len(err.splitlines()) == 1
    # a robot scenario: the same checks (the one session for 1..n joints)
    assert cli_main(["pil", "arm2_benchmark", "--out", str(tmp_path), "--set",
                     "nonsense=1@3"]) == 2
    assert capsys.readouterr().err.strip().startswith("rfpt: error: pil.set.nonsense")
    assert not (tmp_path / "build").exists()
