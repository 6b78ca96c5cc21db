"""`oddmem compare` on the seed-matched mesh / spectral pairs of the odd-claim runs
(docs/validation/odd_claim.md): the same box, set and seed in both methods.

    python docs/validation/odd_claim/compare_pairs.py RUN_DIR OUT.json

RUN_DIR holds mesh_L{box}_{set}_s{seed}.h5 and spec_L{box}_{set}_s{seed}.h5 (the names
make_scenes.py gives); OUT.json keeps, per "L{box}/{set}/s{seed}", the verdict and its
numbers (not the per-point tables): agree, confidence, z_threshold, n_tests, the max
|z| overall and per observable, whether boxes and moduli match, the warnings.
"""
import json
import sys
from pathlib import Path

import oddmem
from oddmem.jsonsafe import jsonable


def verdict(mesh, spectral):
    res = oddmem.compare(mesh, spectral)
    return {"agree": res["agree"], "confidence": res["confidence"],
            "z_threshold": res["z_threshold"], "n_tests": res["n_tests"],
            "max_abs_z_all": res["max_abs_z"],
            "max_abs_z": {k: v["max_abs_z"] for k, v in res["observables"].items()},
            "box_match": res["box_match"], "moduli_match": res["moduli_match"],
            "warnings": res["warnings"]}


def main(run_dir, out):
    verdicts = {}
    for mesh in sorted(run_dir.glob("mesh_L*_s*.h5")):
        spectral = mesh.with_name(mesh.name.replace("mesh_", "spec_", 1))
        if spectral.exists():
            box, rest = mesh.stem[len("mesh_"):].split("_", 1)
            which, seed = rest.rsplit("_", 1)
            verdicts[f"{box}/{which}/{seed}"] = verdict(mesh, spectral)
    out.write_text(json.dumps(jsonable(verdicts), indent=1) + "\n")


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
