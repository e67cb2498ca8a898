"""CLI sub-command ``rfpt identify LOG --model KIND --out DIR``."""

from __future__ import annotations

import argparse

from .._cli_common import add_command


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``identify`` to the ``rfpt`` command line."""
    from ..logs._cli import add_mapping_options

    p = add_command(sub, "identify", cmd_identify,
                    "identify a model, the sensor noise and the timing from a log", out=True)
    p.add_argument("log", nargs="?", help="the log file, or a ROS 2 bag folder")
    p.add_argument("--model", required=True, choices=["affine", "van_der_pol", "dc_motor",
                                                       "robot"], help="the model to identify")
    p.add_argument("--scenario", help="scenario whose controller, trajectory and actuator the "
                   "identified scenario keeps (dc_motor: also its datasheet, for the known "
                   "electrical constants; robot: its URDF for the kinematics)")
    p.add_argument("--urdf", help="robot: the URDF (kinematics; its inertias are the prior of "
                   "the physically consistent fit)")
    p.add_argument("--cutoff", type=float, default=None, metavar="HZ",
                   help="cutoff of the zero-phase Butterworth filter (default: 20 Hz for a "
                        "robot, 10 Hz for one axis)")
    p.add_argument("--holdout", type=float, default=0.3, metavar="FRACTION",
                   help="the last fraction of the log kept out of the fit to test it "
                        "(default 0.3)")
    p.add_argument("--excitation", action="store_true",
                   help="robot: write an excitation trajectory (excitation.csv, a finite "
                        "Fourier series within the joint limits) instead of identifying")
    p.add_argument("--duration", type=float, default=60.0, help="--excitation: length [s]")
    p.add_argument("--seed", type=int, default=0, help="--excitation: seed of the search")
    add_mapping_options(p)


def cmd_identify(args: argparse.Namespace) -> int:
    """Least squares on filtered signals (docs/logs.md): one-axis models (affine, van_der_pol,
    dc_motor) or a robot (Pinocchio's joint-torque regressor with friction and armature, base
    parameters, physically consistent values), the sensor noise, the cycle timing and the
    transport delay.  Writes identified.toml (a scenario ready for rfpt run / tune),
    identification.json and report.md with figures under --out."""
    from ._command import run_identify

    return run_identify(args)
