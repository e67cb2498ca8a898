"""Build the pendulum FMUs (co-simulation) from pendulum_fmu3.py (FMI 3, pythonfmu3) and
pendulum_fmu2.py (FMI 2, pythonfmu); no network, no compiler.

    python examples/user_plant/build_fmu.py [DEST] [--fmi 3|2|both]

Writes ``Pendulum.fmu`` (FMI 3) and ``Pendulum2.fmu`` (FMI 2) into DEST (default: this folder;
the FMUs are build products, not committed).  ``pendulum.py`` goes into each FMU beside the
slave: the FMU steps with the very equation of the compiled right-hand side.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def build(dest: str | Path = HERE, fmi: str = "3") -> Path:
    """Build one pendulum FMU (``fmi`` "3" or "2") into ``dest``; returns its path."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    if fmi == "3":
        from pythonfmu3 import FmuBuilder

        script, target = HERE / "pendulum_fmu3.py", dest / "Pendulum.fmu"
    elif fmi == "2":
        from pythonfmu import FmuBuilder

        script, target = HERE / "pendulum_fmu2.py", dest / "Pendulum2.fmu"
    else:
        raise ValueError(f"--fmi must be 2 or 3, got {fmi!r}")
    with tempfile.TemporaryDirectory() as tmp:
        built = FmuBuilder.build_FMU(script, dest=tmp, project_files={HERE / "pendulum.py"})
        shutil.move(str(built), target)
    return target


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dest", nargs="?", default=str(HERE))
    ap.add_argument("--fmi", choices=("2", "3", "both"), default="both")
    args = ap.parse_args()
    for v in ("3", "2") if args.fmi == "both" else (args.fmi,):
        print(build(args.dest, v))


if __name__ == "__main__":
    main()
