"""The table of acceleration_barostat.md from the reduced data beside this file
(RUN.json written by analyse.py, fixed.json by fixed_box.py): python table.py"""
import json
import os

HERE = os.path.dirname(os.path.abspath(__file__))
RUNS = ["tau10", "tau05", "tau0002", "tau0002_dt4", "tau4e5_dt4", "tau0002_dt2", "plain",
        "plain_tau001", "plain_dt13"]


def row(name):
    d = json.load(open(os.path.join(HERE, name + ".json")))
    fit = d["fit"]["auto"]
    eta, free = fit["eta"], fit["systematics"]["tension_free"]
    half = fit["relaxation_times"]["half_to_half"]
    return (f"| {name} | {d['mean_P']:.4f} +- {d['P_err']:.4f} | {d['cff_qmin_mean']:.4f} +- "
            f"{d['cff_qmin_err']:.4f} | {eta['value']:.3f} +- {eta['error']:.3f} | "
            f"{free['value']:.3f} +- {free['error']:.3f} | {half['difference']:+.3f} +- "
            f"{half['error']:.3f} | {d['cpu_s']:.0f} |")


if __name__ == "__main__":
    print("| run | P (blocks) | C_ff(q_min) | eta (tension -P) | eta (free) | eta half to half "
          "| CPU s |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for name in RUNS:
        if os.path.exists(os.path.join(HERE, name + ".json")):
            print(row(name))
    fixed = json.load(open(os.path.join(HERE, "fixed.json")))
    print(f"\nfixed box at eps0 = {fixed['eps0_fixed']:.5f}: P = {fixed['mean_P']:.4f}, "
          f"C_ff(q_min) = {fixed['cff_qmin_mean']:.4f} +- {fixed['cff_qmin_err']:.4f}")
    for s in fixed["shells"]:
        print(f"  q = {s['q']:.4f}: fixed {s['fixed']:.5g} +- {s['fixed_err']:.2g}, "
              f"tau = 0.002 {s['slaved']:.5g} +- {s['slaved_err']:.2g}")
