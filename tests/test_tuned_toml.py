"""The tuned scenario of ``rfpt tune`` (issue 22, "Why": it stored absolute paths and dropped
the comments): the scenario file's own text with the tuned values, its file references
relative to the output folder."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from rfpt.experiments import load_scenario
from rfpt.tune import tune_scenario

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "user_plant"


def test_the_tuned_toml_keeps_comments_and_relative_paths(tmp_path):
    scen = tmp_path / "mine"
    scen.mkdir()
    shutil.copy(EXAMPLE / "pendulum.py", scen / "pendulum.py")
    text = (EXAMPLE / "pendulum_rhs.toml").read_text()
    text = text.replace("duration = 5.0 ", "duration = 0.5 ")  # short runs; comments kept
    assert "duration = 0.5 " in text
    (scen / "pendulum_rhs.toml").write_text(text)
    out = tmp_path / "out"
    doc = tune_scenario(scen / "pendulum_rhs.toml", out, trials=2, storage=None, seed=0)
    tuned = out / "result" / "pendulum_rhs_tuned.toml"
    got = tuned.read_text()
    for line in text.splitlines():  # every comment of the user's file is still there
        if "#" in line:
            assert "#" + line.split("#", 1)[1] in got, line
    assert str(tmp_path) not in got  # no absolute path of this machine
    assert 'function = "../../mine/pendulum.py:pendulum_rhs"' in got
    sc = load_scenario(tuned)  # and it runs from its folder
    p = doc["best"]["params"]
    assert sc.name == "pendulum_rhs_tuned"
    assert sc.controller.lambda_ == pytest.approx(p["lambda"])
    assert sc.controller.k_c * sc.controller.a_c == pytest.approx(p["kc_ac"])
    moved = tmp_path / "elsewhere"  # the tuned file and the user's folder move together
    shutil.copytree(tmp_path, moved, ignore=shutil.ignore_patterns("elsewhere"))
    assert load_scenario(moved / "out" / "result" / "pendulum_rhs_tuned.toml").name == \
        "pendulum_rhs_tuned"
