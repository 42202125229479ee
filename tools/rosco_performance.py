"""Rotor performance table (Cp, Ct, Cq over pitch x tip-speed ratio) of this package's BEM, in ROSCO's text
format (``Cp_Ct_Cq.txt``, the layout of ``rosco.toolbox.utilities.write_rotor_performance``).

Each point is the simulator's own aerodynamics (the kernel's ``_aero_eval``, as ``trim`` uses it) for a
rigid rotor (no blade or tower deflection, no deflection rates) in steady uniform wind (no shear, no
tower shadow, no turbulence), averaged over a third of a revolution (the 5 deg shaft tilt makes the
loads 1P-periodic per blade, 3P for the rotor). Coefficients use the tip radius: Cp = Q omega / (1/2 rho
pi R^2 V^3), Ct = T / (1/2 rho pi R^2 V^2), Cq = Q / (1/2 rho pi R^3 V^2). Points where the BEM has no
finite solution are written as 0 (ROSCO's EKF only reads the table inside its operating envelope).

``python tools/rosco_performance.py [-o wind_turbine_env/data/rosco/Cp_Ct_Cq.txt]``; no ROSCO needed.
"""
from __future__ import annotations

import argparse
import datetime
import sys
from pathlib import Path

import numpy as np

from wind_turbine_env.simulator import SimConfig, Simulator
from wind_turbine_env.trim import _loads
from wind_turbine_env.turbine import load_turbine
from wind_turbine_env.wind.config import WindConfig
from wind_turbine_env.wind.realization import realize

PITCH_DEG = np.round(np.arange(-2.0, 30.01, 0.5), 4)   # [deg] fine pitch is 2.6 deg; 25 m/s needs ~23 deg
TSR = np.round(np.arange(2.0, 14.01, 0.25), 4)          # rated: 2.143 rad/s x 35 m / 11.5 m/s = 6.5
WIND = 10.0                                             # [m/s] evaluation speed (polars have no Re effect)


def performance_tables(params=None, pitch_deg=PITCH_DEG, tsr=TSR, wind: float = WIND, n_az: int = 6):
    """Cp, Ct, Cq arrays of shape (len(tsr), len(pitch_deg)) (rows TSR, columns pitch, as ROSCO)."""
    p = params or load_turbine()
    w = realize(WindConfig.uniform(wind), np.random.default_rng(0), duration=1.0, rotor_radius=p.tip_radius,
                hub_height=p.hub_height)
    sim = Simulator(p, SimConfig(), [w])
    r = p.tip_radius
    area = np.pi * r * r
    q_dyn = 0.5 * p.air_density * wind * wind
    cp, ct, cq = (np.zeros((len(tsr), len(pitch_deg))) for _ in range(3))
    with np.errstate(all="ignore"):
        for i, lam in enumerate(tsr):
            omega = lam * wind / r
            for j, b in enumerate(pitch_deg):
                _, thrust, torque = _loads(sim, omega, np.deg2rad(b), 0.0, 0.0, n_az)
                if not (np.isfinite(thrust) and np.isfinite(torque)):
                    continue
                cq[i, j] = torque / (q_dyn * area * r)
                cp[i, j] = cq[i, j] * lam
                ct[i, j] = thrust / (q_dyn * area)
    return cp, ct, cq


def write_table(path, pitch_deg, tsr, cp, ct, cq, *, name: str, v_rated: float) -> None:
    """Write the three tables in the layout ROSCO's ``READCpFile`` and ``load_from_txt`` parse."""
    lines = [f"# ----- Rotor performance tables for the {name} wind turbine ----- ",
             (f"# ------------ Written on {datetime.date.today():%b-%d-%y} by tools/rosco_performance.py "
              "(WindTurbineWake BEM) ------------ "), "",
             f"# Pitch angle vector, {len(pitch_deg)} entries - x axis (matrix columns) (deg)",
             "   ".join(f"{b:0.4}" for b in pitch_deg) + "   ",
             f"# TSR vector, {len(tsr)} entries - y axis (matrix rows) (-)",
             "    ".join(f"{t:0.4}" for t in tsr) + "    ",
             "# Wind speed vector - z axis (m/s)", f"{v_rated:0.4}    ", ""]
    for title, tab in (("# Power coefficient", cp), ("#  Thrust coefficient", ct), ("# Torque coefficient", cq)):
        lines += [title, ""]
        lines += ["   ".join(f"{x:.6f}" for x in row) + "   " for row in tab]
        lines += ["", ""]
    Path(path).write_text("\n".join(lines[:-1]) + "\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-o", "--output", default=str(Path(__file__).resolve().parents[1] / "wind_turbine_env" / "data"
                                                    / "rosco" / "Cp_Ct_Cq.txt"))
    ap.add_argument("--v-rated", type=float, default=11.5, help="rated wind speed written in the header [m/s]")
    a = ap.parse_args(argv)
    p = load_turbine()
    cp, ct, cq = performance_tables(p)
    i, j = np.unravel_index(np.argmax(cp), cp.shape)
    print(f"Cp max {cp[i, j]:.4f} at TSR {TSR[i]:g}, pitch {PITCH_DEG[j]:g} deg; "
          f"{int((cp == 0).sum())} of {cp.size} points without a BEM solution", file=sys.stderr)
    Path(a.output).parent.mkdir(parents=True, exist_ok=True)
    write_table(a.output, PITCH_DEG, TSR, cp, ct, cq, name=p.name, v_rated=a.v_rated)
    print(f"wrote {a.output}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
