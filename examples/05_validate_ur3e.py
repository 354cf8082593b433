"""05 — Real UR3e RTDE recordings through the energy model: validation and leave-one-log-out identification.

    python examples/05_validate_ur3e.py [LOG.csv | FOLDER]

With one LOG: the shipped ur3e.toml against that log's measured arm power.  With a FOLDER (default
../shared/power-data/ur3e-rad-dsn2022): for every log of it, `viaopt identify` on that log alone
(starting from ur3e.toml), then `viaopt validate` of the fitted file on each of the other logs, with
whether the fitting log covers the held-out log's joint speeds (a fit extrapolates beyond them).
"""

import sys
import tempfile
from pathlib import Path

from viaopt.identify import identify_log, read_rtde, rtde_trajectory, validate, validate_logs, write_identified
from viaopt.robot import load_robot

here = Path(__file__).parent
base = here / "robots" / "ur3e.toml"
arg = Path(sys.argv[1]) if len(sys.argv) > 1 else here.parents[1] / "shared" / "power-data" / "ur3e-rad-dsn2022"

if arg.is_file():
    log = read_rtde(arg)
    robot = load_robot(robot_file=base)
    res = validate(robot, rtde_trajectory(log), log.t - log.t[0], log.power)
    print(f"measured {res.measured_energy_J:.1f} J, model {res.model_energy_J:.1f} J, "
          f"error {res.energy_error_percent:+.1f} %, RMS power error {res.power_rms_error_W:.1f} W")
    sys.exit(0)

logs = sorted(p for p in arg.iterdir() if p.name.endswith((".csv", ".csv.gz")))
shipped = validate_logs(load_robot(robot_file=base), logs)
print("shipped ur3e.toml: " + ", ".join(f"{Path(r['log']).name} {r['energy_error_percent']:+.2f} %"
                                        for r in shipped["logs"]))
print(f"{'fit on':10s} {'P_l_DC+P_brk [W]':>16s} {'R scale':>8s}  {'held out':10s} {'error [%]':>9s} "
      f"{'RMS power error [W]':>19s}  covered")
with tempfile.TemporaryDirectory() as tmp:
    for fit in logs:
        ident = identify_log(fit, base)
        out = Path(tmp) / f"{fit.stem}-fit.toml"
        out.write_bytes(write_identified(ident, out, base))
        pf = ident.power_fit
        scale = f"{pf.resistance_scale:.3g}" + ("" if "resistance_scale" in pf.identified else " (kept)")
        res = validate_logs(load_robot(robot_file=out), [p for p in logs if p != fit])
        for r in res["logs"]:
            cover = "yes" if r["covered_by_fit"] else "no: " + ", ".join(r["outside_fit"])
            print(f"{fit.name:10s} {pf.P_const_W:16.2f} {scale:>8s}  {Path(r['log']).name:10s} "
                  f"{r['energy_error_percent']:+9.2f} {r['power_rms_error_W']:19.2f}  {cover}")
