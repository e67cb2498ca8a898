"""# Exporting the controller to the C firmware

`rfpt.export` writes the configuration header of a scenario for the portable C99 controller in
`firmware/` (`rfpt export c SCENARIO --out DIR` on the command line), together with golden
vectors of the Python run. Here the header is compiled on the host with gcc, the C controller
replays the Python run's inputs, and its outputs are compared with Python's, cycle by cycle.
"""

from pathlib import Path

import rfpt
from rfpt.export import (
    TOLERANCE_DOUBLE,
    HostController,
    build_host_library,
    export_scenario,
    golden_of,
    relative_errors,
)

sc = rfpt.load_scenario("vdp_double_compartment_noisy").with_overrides({"duration": 2.0})
written = export_scenario(sc, "firmware_config")
header = Path(written["header"])
print(f"wrote {header} ({len(header.read_text().splitlines())} lines)")
print("\n".join(ln for ln in header.read_text().splitlines() if "FINGERPRINT" in ln))

golden = golden_of(sc)
host = HostController(build_host_library(header, "double", "build"))
out = host.replay(golden.inputs, golden.drive)
err = relative_errors(golden.u, out.u, golden.full_scale)
print(f"{golden.n} cycles replayed in C (double): largest error relative to full scale "
      f"{err.max():.2e} (tolerance {TOLERANCE_DOUBLE:.0e})")
assert err.max() <= TOLERANCE_DOUBLE
