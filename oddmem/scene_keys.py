"""Reference of every scene key, generated from the scene schema (`oddmem.scene.SCHEMA`).

The type, the default and the allowed values of a key come from the schema that parses
scenes; its units, the method that reads it and its meaning are in `KEY_DOCS` below (a
method's own section: its `Method.key_docs`, oddmem.methods).
`python -m oddmem.scene_keys` prints the reference as Markdown (`docs/scene-keys.md` is
that text, and a test checks that it stays so). Units: docs/units.md.
"""
from __future__ import annotations

from .methods import REGISTRY
from .scene import (_at_least, _grid, _lengths, _nonneg, _one_of, _positive, REQUIRED,
                    SCHEMA, TOGGLE_SECTIONS)

BOTH = "both"
SPECTRAL = "spectral"
MESH = "mesh"

# Dimensions in the scene's own units (docs/units.md): length (the grid step or lattice
# spacing), energy (that of kT and kappa), time (set by the mobilities: D = 1 makes it
# length^4 / energy).
MODULUS = "energy / length^2"
MOBILITY = "length^4 / (energy time)"

SECTION_DOCS = {
    "model": "Elastic moduli of the sheet (paper Eq. 1).",
    "noise": "Temperature, mobilities and noise strengths (paper Eqs. 3-4).",
    "domain": "The periodic box.",
    "run": "Method, time stepping, sampling, seeds and checkpoints.",
    "barostat": "Present: zero-pressure (or target-pressure) ensemble; absent: fixed box.",
    "acceleration": ("Present: Fourier-accelerated Langevin dynamics, a mobility factor "
                     "a(q) >= 1 per mode on its drift and noise; absent: plain dynamics."),
}
# each registered method documents its own section (oddmem.methods.Method)
SECTION_DOCS.update((name, method.section_doc) for name, method in REGISTRY.items())

# section -> key -> (units, method, meaning)
KEY_DOCS = {
    "model": {
        "lam": (MODULUS, BOTH, "Lamé lambda. Mesh: the constitutive lambda; the sheet's "
                "continuum lambda is lam + 8 C2 (DESIGN 3.4)."),
        "mu": (MODULUS, BOTH, "Lamé mu (shear modulus)."),
        "kappa": ("energy", BOTH, "Bending rigidity (mesh: dihedral khat = 2 kappa / sqrt 3)."),
        "K_odd": (MODULUS, BOTH, "Odd modulus K^o of the elastic tensor (paper Eq. 1)."),
        "A_odd": (MODULUS, BOTH, "Odd modulus A^o (antisymmetric stress, paper Eq. 1)."),
        "codim": ("-", BOTH, "Number d_c of flexural fields f^a; the mesh supports 1."),
        "sigma0": (MODULUS, SPECTRAL, "Homogeneous isotropic stress (tension > 0); the mesh "
                   "refuses it (use [barostat] target)."),
    },
    "noise": {
        "kT": ("energy", BOTH, "Temperature; 0 runs the deterministic dynamics."),
        "D": (MOBILITY, BOTH, "In-plane mobility."),
        "D_f": (MOBILITY, BOTH, "Flexural (out-of-plane) mobility."),
        "L": (MOBILITY, BOTH, "In-plane noise strength; not given: L = D "
              "(fluctuation-dissipation)."),
        "L_f": (MOBILITY, BOTH, "Flexural noise strength; not given: L_f = D_f."),
    },
    "domain": {
        "n": ("-", BOTH, "Grid points (spectral) or lattice vertices (mesh) per direction, "
              "[n_x, n_y]."),
        "spacing": ("length", SPECTRAL, "Grid step; the box is n * spacing. The mesh's "
                    "lattice spacing is 1."),
        "length": ("length", BOTH, "Box [L_x, L_y]; not given: n * spacing. A mesh accepts "
                   "only its lattice's box [n_x, n_y sqrt(3)/2]."),
    },
    "run": {
        "method": ("-", BOTH, "Which solver runs the scene."),
        "dt": ("time", BOTH, "Time step (docs/choosing.md for its limits)."),
        "steps": ("steps", BOTH, "Production steps after `equilibrate` (`--steps` "
                  "overrides it)."),
        "equilibrate": ("steps", BOTH, "Steps before sampling starts."),
        "sample_every": ("steps", BOTH, "Steps between samples of the spectra."),
        "block_samples": ("samples", BOTH, "Samples per block; the errors come from the "
                          "block means."),
        "seed": ("-", BOTH, "Seed of the noise."),
        "stream": ("-", BOTH, "Independent stream of the same seed (sweep points, "
                   "ensembles)."),
        "initial": ("-", BOTH, "Initial fields: flat, or drawn from the harmonic "
                    "distribution."),
        "threads": ("-", BOTH, "FFTW and numba threads; the run's numbers do not depend "
                    "on it."),
        "snapshot_every": ("steps", BOTH, "Steps between field snapshots; 0: none."),
        "checkpoint_seconds": ("wall-clock s", BOTH, "Wall time between commits of the run "
                               "file."),
        "checkpoint_steps": ("steps", BOTH, "Also commit every N steps; 0: by time only."),
        "check_every": ("steps", BOTH, "Steps between blow-up (and mesh fold) checks."),
    },
    "barostat": {
        "target": (MODULUS, BOTH, "Target pressure (2-D: force per length)."),
        "tau": ("time", BOTH, "Relaxation time of the box."),
    },
    "acceleration": {
        "max_factor": ("-", BOTH, "Cap on the mobility factor a(q); not given: no cap."),
        "inplane": ("-", BOTH, "Accelerate the in-plane field u."),
        "flexural": ("-", BOTH, "Accelerate the flexural field f."),
        "reference": ("-", BOTH, "Rates a(q) is set from: the bare harmonic ones, or the "
                      "spectra measured during [run] equilibrate (frozen at its end)."),
    },
}
KEY_DOCS.update((name, {key: (units, name, meaning)
                        for key, (units, meaning) in method.key_docs.items()})
                for name, method in REGISTRY.items())


def allowed_values(check):
    """What a schema check accepts, in words."""
    if check is None:
        return "any"
    named = {_positive: "> 0", _nonneg: ">= 0", _grid: "two even integers >= 4",
             _lengths: "two numbers > 0"}
    if check in named:
        return named[check]
    factory = check.__qualname__.split(".")[0]
    cells = [c.cell_contents for c in check.__closure__ or ()]
    if factory == _at_least.__name__:
        return f">= {cells[0]}"
    if factory == _one_of.__name__:
        return ", ".join(f"`{_value(v)}`" for v in cells[0])
    raise ValueError(f"no description of the check {check.__qualname__}")


def _value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return repr(v)


def default_text(default):
    if default is REQUIRED:
        return "required"
    if default is None:
        return "not set"
    return f"`{_value(default)}`"


def undocumented_keys():
    """Schema keys without a KEY_DOCS entry, and KEY_DOCS entries without a schema key."""
    schema = {(s, k) for s, keys in SCHEMA.items() for k in keys}
    docs = {(s, k) for s, keys in KEY_DOCS.items() for k in keys}
    return sorted(schema - docs), sorted(docs - schema)


def reference_markdown():
    """The scene-key reference as Markdown (docs/scene-keys.md)."""
    lines = ["# Scene keys", "",
             "<!-- Generated by `python -m oddmem.scene_keys` from the scene schema; "
             "do not edit. -->", "",
             "Every key of a scene file, by section: its type, default, allowed values, "
             "units ([units](units.md)), the method that reads it and what it does. "
             "Unknown keys are an error. A scene example: `oddmem/scenes/default.toml`; "
             "the contract: [DESIGN 4.1](DESIGN.md).", ""]
    for section, keys in SCHEMA.items():
        kind = "optional, its presence is a setting" if section in TOGGLE_SECTIONS else (
            "optional" if all(d is not REQUIRED for _, d, _ in keys.values())
            else "required")
        lines += [f"## [{section}] ({kind})", "", SECTION_DOCS[section], "",
                  "| key | type | default | allowed | units | method | meaning |",
                  "|---|---|---|---|---|---|---|"]
        for key, (kind_, default, check) in keys.items():
            units, method, meaning = KEY_DOCS[section][key]
            lines.append(f"| `{key}` | {kind_} | {default_text(default)} | "
                         f"{allowed_values(check)} | {units} | {method} | {meaning} |")
        lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    print(reference_markdown(), end="")
