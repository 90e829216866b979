"""A vibrated guide: the guide moves back and forth along the normal to the band.

The study group suggested vibrating guide G to smooth out stick-slip in the pull-out. Here the
guide's centre moves as A sin(2 pi f t) along the bisector of the band's turn over it (the
direction of the normal reaction), and the steady line is solved at phases of the cycle. That
is a quasi-steady picture, valid while f is well below the line's lowest elastic and
transverse wave frequencies (``quasi_steady_ratio`` = f times the longest span over the
transverse wave speed sqrt(F / m0); it should be << 1).

What it gives, per cycle: the change of the wrap angle over the guide and so of the capstan
factor e^(mu phi) and of the tension at the nip, and the change of the path length. A guide
moving along the normal lengthens and shortens the path; the mass the line stores then
changes at dM/dt, and mass balance sets the speed at which tow is drawn off the bed,
u_exit = (q_nip + dM/dt) / rho_exit. If the modulation of u_exit reaches the mean pull-off
speed, the bed sees the tow stop, or be pushed back, once per cycle.

What it cannot give: stick-slip itself. The steady model has one Coulomb friction
coefficient with sgn(u - V) (no static/kinetic difference, no velocity weakening), no time
derivatives on the line, and no dynamics of the bed, so it has no stick-slip to suppress.
Whether vibration removes stick-slip needs the unsteady band equations (the balances with
their time derivatives kept) with a friction law that has it, and the bed's own response.
"""

from __future__ import annotations

import math

import numpy as np

from plaiting.towline.line import LineDef
from plaiting.towline.solve import compile_line, solve, summary


def guide_normal(line: LineDef, name: str, base_summary: dict, base_sol) -> tuple[float, float]:
    """Unit normal (towards the inside of the turn) at support ``name`` of a solved line."""
    k = [s.name for s in line.support].index(name)
    th_in = base_sol.walk.spans[k].state[1]
    th_out = base_sol.z[1 + k + 1]
    bis = 0.5 * (th_in + th_out)
    sgn = 1.0 if base_sol.pb.turn[k] > 0 else -1.0  # ccw: centre to the left of travel
    return (-sgn * math.sin(bis), sgn * math.cos(bis))


def vibrate(line: LineDef, name: str, n_phases: int = 16) -> dict:
    """The line over one cycle of guide ``name``'s vibration (amplitude, frequency from the
    line file). Returns per-phase arrays and their ranges (SI)."""
    sup = {s.name: s for s in line.support}[name]
    amp, freq = sup.vibration_amplitude_m, sup.vibration_frequency_hz
    base = solve(compile_line(line))
    bsum = summary(base)
    nx, ny = guide_normal(line, name, bsum, base)
    k = [s.name for s in line.support].index(name)
    phases = np.linspace(0.0, 2 * math.pi, n_phases, endpoint=False)
    rows, guess = [], base.z
    for ph in phases:
        off = amp * math.sin(ph)
        sol = solve(compile_line(line, offsets_m={name: (off * nx, off * ny)}), guess)
        guess = sol.z
        s = summary(sol)
        s["wrap_deg"] = s["supports"][k]["wrap_deg"]
        rows.append(s)
    nip_t = np.array([r["nip_tension_N"] for r in rows])
    wrap = np.array([r["wrap_deg"] for r in rows])
    mass = np.array([r["stored_unstretched_m"] for r in rows]) * line.band.mass_per_m_kg
    flow = np.array([r["flow_kg_per_s"] for r in rows])
    omega = 2 * math.pi * freq
    # dM/dt by the spectral derivative of the periodic samples
    m_hat = np.fft.rfft(mass)
    kk = np.arange(len(m_hat))
    dmdt = np.fft.irfft(1j * kk * m_hat, n=n_phases) * omega
    rho_exit_kg = line.band.mass_per_m_kg / (1.0 + line.exit.tension_N / line.band.modulus_N)
    u_exit = (flow + dmdt) / rho_exit_kg
    f_eff = min(r["supports"][k]["tension_in_N"] for r in rows)
    c_trans = math.sqrt(f_eff / line.band.mass_per_m_kg)
    longest = max(np.hypot(*np.diff(np.array(
        [[line.exit.x_m, line.exit.y_m]] + [[s.x_m, s.y_m] for s in line.support]
        + [[line.nip.x_m, line.nip.y_m]]), axis=0).T))
    return {
        "guide": name, "amplitude_m": amp, "frequency_hz": freq, "phases": int(n_phases),
        "converged": all(r["converged"] for r in rows),
        "wrap_deg": {"min": float(wrap.min()), "max": float(wrap.max())},
        "nip_tension_N": {"mean": float(nip_t.mean()), "min": float(nip_t.min()),
                          "max": float(nip_t.max())},
        "exit_speed_m_per_s": {"mean": float(u_exit.mean()), "min": float(u_exit.min()),
                               "max": float(u_exit.max())},
        "pull_off_reverses": bool(u_exit.min() < 0),
        "quasi_steady_ratio": float(freq * longest / c_trans),
        "base_nip_tension_N": bsum["nip_tension_N"],
    }
