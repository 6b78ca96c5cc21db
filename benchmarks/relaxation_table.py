"""Cost and relaxation times sampled, per run file (docs/validation/paper_spectral_runs.md).

For each run file: kappa/kT, grid, dt, steps, CPU seconds, the time sampled T, and the
integrated autocorrelation time tau_int of |f_q|^2 at the two q_min modes (q_x, 0) and
(0, q_y), from the stored block means:

    tau_int = T_block tau_b var(block means) / mean^2,

tau_b the autocorrelation time of the block series in blocks
(compare.measure.integrated_time, floored at 1) and mean^2 the variance of |f_q|^2 of
one complex Gaussian mode (exponentially distributed). It is emcee's convention
(var of the mean over T = var tau_int / T; 1/r for an OU mode of rate r), valid whether
a block is shorter or longer than tau_int. T / tau_int is the number of relaxation times
sampled; C_ff(q_min) is given with its block error.

    python benchmarks/relaxation_table.py RUN.h5 [RUN.h5 ...] [--markdown]
"""
from __future__ import annotations

import argparse
import json

import h5py
import numpy as np

from compare.measure import integrated_time, mean_and_error
from oddmem.scene import parse_scene

Q_MIN_MODES = ((0, 1), (1, 0))   # (iy, ix) of (q_x, 0) and (0, q_y) in fftfreq order


def tau_int_from_blocks(series, t_block):
    """tau_int (time units) of |f_q|^2 per column of the block-mean series (nb, k)."""
    tau_b = integrated_time(series)
    return t_block * tau_b * series.var(0, ddof=1) / series.mean(0) ** 2


def file_row(path):
    with h5py.File(path, "r") as h5:
        scene = parse_scene(h5.attrs["scene"])
        spectra = h5["spectra"]
        dt_sample = float(spectra.attrs["sample_interval_time"])
        n_samples = int(spectra.attrs["n_samples"])
        blocks = np.array(spectra["blocks/ff"])
        cpu = float(h5.attrs.get("cpu_seconds", np.nan))
        steps = int(h5.attrs.get("steps_done", 0))
        status = h5.attrs.get("status", "?")
    if len(blocks) < 2:  # nothing sampled yet (a run still equilibrating)
        blocks = np.full((2,) + blocks.shape[1:], np.nan)
    series = np.stack([blocks[:, iy, ix] for iy, ix in Q_MIN_MODES], 1)
    t_block = scene.run.block_samples * dt_sample
    with np.errstate(invalid="ignore"):
        tau = tau_int_from_blocks(series, t_block)
        m, se, _ = mean_and_error(series.mean(1)[:, None])
    sampled = n_samples * dt_sample
    return {"file": str(path), "status": str(status), "kappa_over_kT": m_kk(scene),
            "n": list(scene.domain.n), "dt": scene.run.dt, "steps": steps,
            "cpu_s": cpu, "time_sampled": sampled, "tau_int": float(tau.mean()),
            "relaxation_times": float(sampled / tau.mean()), "n_blocks": n_samples // scene.run.block_samples,
            "c_ff_qmin": float(m[0]), "c_ff_qmin_rel_err": float(se[0] / m[0])}


def m_kk(scene):
    return scene.model.kappa / scene.noise.kT if scene.noise.kT > 0 else float("inf")


def markdown(rows):
    head = ("| file | kappa/kT | n | dt | steps | CPU s | T sampled | tau_int(q_min) | "
            "T / tau_int | C_ff(q_min) | rel. err |\n|---|---:|---|---:|---:|---:|---:|"
            "---:|---:|---:|---:|")
    lines = [head]
    for r in rows:
        lines.append(f"| {r['file'].split('/')[-1]} | {r['kappa_over_kT']:g} | "
                     f"{r['n'][0]}x{r['n'][1]} | {r['dt']:g} | {r['steps']} | "
                     f"{r['cpu_s']:.0f} | {r['time_sampled']:.4g} | {r['tau_int']:.3g} | "
                     f"{r['relaxation_times']:.3g} | {r['c_ff_qmin']:.4g} | "
                     f"{100 * r['c_ff_qmin_rel_err']:.1f} % |")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="+")
    ap.add_argument("--markdown", action="store_true")
    args = ap.parse_args()
    rows = [file_row(p) for p in args.files]
    print(markdown(rows) if args.markdown else json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
