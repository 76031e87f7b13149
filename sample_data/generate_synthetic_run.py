"""Generate the SYNTHETIC full-length API RP 19D run bundled as sample_data/synthetic_run.tsv.gz.

This is not a measurement.  It imitates the thesis lab's export (Table 7 headers,
tab-delimited, h:mm:ss elapsed time) for a MaxPROP ISP G2 16/30 pack at 250 degF
in 2 wt % KCl:

* a 2 h conditioning hold at 290 psi net, then holds of 50 h at 2,000, 4,000,
  6,000, 8,000 and 10,000 psi net, reached with 100 psi/min ramps;
* back pressure ~400 psi gauge, temperature 121.1 degC with a daily wobble;
* one record every ~10.15 s (jittered), ~90,000 records over ~254 h;
* 2.6 ml/min, and in the last 2 h of each test hold four rates
  (2, 4, 6, 8 ml/min, 30 min each) for the multi-rate Darcy check;
* stage permeability and width equal to thesis Table 8 at 290, 4,000-10,000 psi
  (2,000 psi interpolated: width linear, permeability log-linear in stress),
  with a small settling transient after each load step;
* dp from Darcy's law with the IAPWS-2008 + Mao-Duan reference viscosity
  (labkit.fluids, method "reference"), plus transducer noise;
* the "k [D]" column is what the lab software would print: Darcy from the
  noisy logged values with the same reference viscosity.

Run from the repository root (seeded, so the output is reproducible):
    python sample_data/generate_synthetic_run.py
"""
from __future__ import annotations

import gzip
import warnings
from pathlib import Path

import numpy as np

SEED = 19
HERE = Path(__file__).resolve().parent
OUT = HERE / "synthetic_run.tsv.gz"

PSI = 6894.757293168361
DARCY = 9.869233e-13
FLOW_WIDTH = 1.5 * 0.0254
PORT_SPACING = 5.0 * 0.0254
OFFSET_1, OFFSET_2 = 27.1e-3, 25.8e-3  # sensor zero offsets [m]

# thesis Table 8 (measured averages), 2,000 psi interpolated
TABLE8_STRESS = np.array([290.0, 4000.0, 6000.0, 8000.0, 10000.0])
TABLE8_K = np.array([564.2, 509.0, 429.5, 328.0, 190.9])
TABLE8_W = np.array([4.700, 4.589, 4.381, 4.245, 4.055])
HOLDS_PSI = [290.0, 2000.0, 4000.0, 6000.0, 8000.0, 10000.0]
HOLD_H = [2.0, 50.0, 50.0, 50.0, 50.0, 50.0]
RAMP_RATE = 100.0 / 60.0  # psi/s


def k_of_stress(s_psi):
    return np.exp(np.interp(s_psi, TABLE8_STRESS, np.log(TABLE8_K)))


def w_of_stress(s_psi):
    return np.interp(s_psi, TABLE8_STRESS, TABLE8_W)


def schedule():
    """Piecewise-linear net stress: list of (t_start, t_end, s_start, s_end, hold_index or None)."""
    pieces, t = [], 0.0
    for i, (s, h) in enumerate(zip(HOLDS_PSI, HOLD_H)):
        if i > 0:
            dur = (s - HOLDS_PSI[i - 1]) / RAMP_RATE
            pieces.append((t, t + dur, HOLDS_PSI[i - 1], s, None))
            t += dur
        pieces.append((t, t + h * 3600, s, s, i))
        t += h * 3600
    return pieces, t


def main():
    from labkit import fluids

    rng = np.random.default_rng(SEED)
    pieces, t_total = schedule()
    n = int(t_total / 10.15)
    t = np.cumsum(np.r_[0.0, 10.15 + rng.uniform(-0.6, 0.6, n - 1)])
    t = t[t <= t_total]
    n = t.size

    stress = np.empty(n)
    hold_idx = np.full(n, -1)
    since_step = np.zeros(n)
    hold_end = np.zeros(n)
    for t0, t1, s0, s1, hi in pieces:
        m = (t >= t0) & (t < t1) if t1 < t_total else (t >= t0)
        stress[m] = s0 + (s1 - s0) * (t[m] - t0) / (t1 - t0)
        if hi is not None:
            hold_idx[m] = hi
            since_step[m] = t[m] - t0
            hold_end[m] = t1

    tau = 2 * 3600.0
    settle = np.where(hold_idx >= 0, np.exp(-since_step / tau), 0.0)
    width_true = (w_of_stress(stress) + 0.02 * settle) * 1e-3
    k_true = k_of_stress(stress) * (1 + 0.01 * settle) * DARCY

    # flow: 2.6 ml/min; four rates in the last 2 h of each 50 h hold
    q = np.full(n, 2.6)
    to_end = hold_end - t
    multi = (hold_idx >= 1) & (to_end <= 2 * 3600)
    level = np.clip(((2 * 3600 - to_end) // 1800).astype(int), 0, 3)
    q[multi] = np.array([2.0, 4.0, 6.0, 8.0])[level[multi]]
    q = q * (1 + 0.004 * rng.standard_normal(n))
    q_si = q * 1e-6 / 60

    temperature_c = 121.1 + 0.3 * np.sin(2 * np.pi * t / 86400) + 0.12 * rng.standard_normal(n)
    back_psi = 400 + 8 * np.sin(2 * np.pi * t / (37 * 3600)) + 2.5 * rng.standard_normal(n)
    closure_psi = stress + back_psi + 4.0 * rng.standard_normal(n)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mu, _ = fluids.viscosity_kernel(temperature_c + 273.15, (back_psi * PSI) + 101325.0, 2.0, "reference")
    area = width_true * FLOW_WIDTH
    dp_true = q_si * mu * PORT_SPACING / (k_true * area)
    dp = dp_true * (1 + 0.003 * rng.standard_normal(n)) + 0.3 * rng.standard_normal(n)

    w1 = width_true + 0.008e-3 + 0.004e-3 * rng.standard_normal(n)
    w2 = width_true - 0.008e-3 + 0.004e-3 * rng.standard_normal(n)
    lt321, lt322 = w1 + OFFSET_1, w2 + OFFSET_2
    # what the lab software prints, from the logged (rounded) values
    w1_r, w2_r = np.round(w1 * 1e3, 3), np.round(w2 * 1e3, 3)
    wavg = (w1_r + w2_r) / 2
    a_cm2 = wavg * 1e-3 * FLOW_WIDTH * 1e4
    dp_mbar = np.round(dp / 100, 4)
    q_r = np.round(q, 3)
    with np.errstate(divide="ignore", invalid="ignore"):
        k_lab = (q_r * 1e-6 / 60) * mu * PORT_SPACING / (a_cm2 * 1e-4 * dp_mbar * 100) / DARCY

    def hms(sec):
        s = np.round(sec).astype(int)
        return [f"{v // 3600}:{(v // 60) % 60:02d}:{v % 60:02d}" for v in s]

    header = ["Elapsed Time [hh:mm:ss]", "Pc [bar]", "Pp [bar]", "Closure Stress [bar]", "LT-321 [mm]",
              "LT-322 [mm]", "wf1 [mm]", "wf2 [mm]", "wfAVG [mm]", "A [cm²]", "Q [ml/min]", "Δp [mbar]",
              "T [°C]", "k [D]"]
    pc_bar = closure_psi * PSI / 1e5
    pp_bar = back_psi * PSI / 1e5
    cols = [
        hms(t),
        np.char.mod("%.2f", pc_bar), np.char.mod("%.2f", pp_bar), np.char.mod("%.2f", pc_bar - pp_bar),
        np.char.mod("%.3f", lt321 * 1e3), np.char.mod("%.3f", lt322 * 1e3),
        np.char.mod("%.3f", w1_r), np.char.mod("%.3f", w2_r), np.char.mod("%.4f", wavg),
        np.char.mod("%.5f", a_cm2), np.char.mod("%.3f", q_r), np.char.mod("%.4f", dp_mbar),
        np.char.mod("%.2f", temperature_c), np.char.mod("%.1f", k_lab),
    ]
    lines = [
        "# SYNTHETIC DATA - not a measurement. Generated by sample_data/generate_synthetic_run.py "
        f"(seed {SEED}) to imitate a 250 degF API RP 19D run of MaxPROP ISP G2 16/30.",
        "# synthetic: true",
        "# stage targets: thesis Table 8 (2,000 psi interpolated)",
        "\t".join(header),
    ]
    body = ["\t".join(row) for row in zip(*cols)]
    text = "\r\n".join(lines + body) + "\r\n"
    with open(OUT, "wb") as fh:
        # mtime=0 keeps the gzip bytes reproducible
        fh.write(gzip.compress(text.encode("utf-8"), compresslevel=9, mtime=0))
    print(f"wrote {OUT} ({n} records, {t[-1] / 3600:.1f} h, {OUT.stat().st_size / 1e6:.2f} MB)")


if __name__ == "__main__":
    main()
