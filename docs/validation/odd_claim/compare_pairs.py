"""`oddmem compare` on the seed-matched mesh / spectral pairs of the odd-claim runs
(docs/validation/odd_claim.md): the same box, set and seed in both methods.

    python docs/validation/odd_claim/compare_pairs.py RUN_DIR OUT.json

RUN_DIR holds mesh_L{box}_{set}_s{seed}.h5 and spec_L{box}_{set}_s{seed}.h5 (the names
make_scenes.py gives; pairs with a run not yet finished are left out). OUT.json keeps,
per "L{box}/{set}/s{seed}", the verdict and its numbers (not the per-point tables):
agree, confidence, z_threshold, n_tests, the max |z| overall and per observable, the
mesh/spectral ratio per observable over the retained |q| bins below Q_LOW
(inverse-variance means of each), whether boxes and moduli match, the warnings.
"""
import json
import sys
from pathlib import Path

import numpy as np

import oddmem
from oddmem.jsonsafe import jsonable

Q_LOW = 0.45   # the lowest |q| bins: x = q / q_th <= 0.5 in the 32 and 48 boxes


def low_q_ratio(cut):
    """(mesh / spectral, its error) of one observable over the retained bins below Q_LOW."""
    q = np.asarray(cut["q"])
    ratios = {}
    for k in ("ff", "u1u1", "u1u2", "u2u2"):
        c = cut[k]
        sel = (q <= Q_LOW) & ~np.asarray(c["excluded"], bool)
        if not sel.any():
            continue
        pooled = []
        for x, se in ((c["a"], c["se_a"]), (c["b"], c["se_b"])):
            w = np.asarray(se)[sel] ** -2.0
            pooled.append((np.sum(w * np.asarray(x)[sel]) / np.sum(w), np.sum(w) ** -0.5))
        (a, ea), (b, eb) = pooled
        ratios[k] = [float(a / b), float(abs(a / b) * np.hypot(ea / a, eb / b))]
    return ratios


def verdict(mesh, spectral):
    res = oddmem.compare(mesh, spectral)
    return {"agree": res["agree"], "confidence": res["confidence"],
            "z_threshold": res["z_threshold"], "n_tests": res["n_tests"],
            "max_abs_z_all": res["max_abs_z"],
            "max_abs_z": {k: v["max_abs_z"] for k, v in res["observables"].items()},
            "low_q_ratio": low_q_ratio(res["cuts"]["bins"]),
            "box_match": res["box_match"], "moduli_match": res["moduli_match"],
            "warnings": res["warnings"]}


def finished(path):
    """Whether the run file exists and its run ran to the end (not one still running)."""
    return path.exists() and oddmem.open_run(path).provenance.get("status") == "done"


def main(run_dir, out):
    verdicts = {}
    for mesh in sorted(run_dir.glob("mesh_L*_s*.h5")):
        spectral = mesh.with_name(mesh.name.replace("mesh_", "spec_", 1))
        if finished(mesh) and finished(spectral):
            box, rest = mesh.stem[len("mesh_"):].split("_", 1)
            which, seed = rest.rsplit("_", 1)
            verdicts[f"{box}/{which}/{seed}"] = verdict(mesh, spectral)
    out.write_text(json.dumps(jsonable(verdicts), indent=1) + "\n")


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
