"""The scene: one TOML file that fully specifies a run (DESIGN.md 4.1).

`load_scene(path)` / `parse_scene(text)` parse and validate once; every problem raises
`SceneError` whose message names the key and the violated condition. The command line
turns it into exit code 2 before anything is written.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from types import MappingProxyType

from .errors import InputError
from .linear import stability_violation


class SceneError(InputError):
    """Invalid scene (exit 2); `str(err)` is the one-line message shown to the user."""

    prefix = "scene: "


def _positive(v):
    return None if v > 0 else "must be > 0"


def _nonneg(v):
    return None if v >= 0 else "must be >= 0"


def _at_least(n):
    return lambda v: None if v >= n else f"must be >= {n}"


def _one_of(*choices):
    return lambda v: None if v in choices else f"must be one of {', '.join(map(repr, choices))}"


def _grid(v):
    if len(v) != 2:
        return "must be a list of two integers [n_x, n_y]"
    if min(v) < 4:
        return "each entry must be >= 4"
    if any(n % 2 for n in v):
        return "each entry must be even"
    return None


def _lengths(v):
    if len(v) != 2:
        return "must be a list of two numbers [L_x, L_y]"
    if min(v) <= 0:
        return "each entry must be > 0"
    return None


FLOAT, INT, BOOL, STR, GRID, LENGTHS = "float", "int", "bool", "str", "grid", "lengths"
MESH_ROW_HEIGHT = math.sqrt(3.0) / 2.0   # triangular lattice, spacing 1 (DESIGN 3.4)
REQUIRED = object()

# section -> key -> (type, default, check)
SCHEMA = {
    "model": {
        "lam": (FLOAT, REQUIRED, None),
        "mu": (FLOAT, REQUIRED, _positive),
        "kappa": (FLOAT, REQUIRED, _positive),
        "K_odd": (FLOAT, 0.0, None),
        "A_odd": (FLOAT, 0.0, None),
        "codim": (INT, 1, _at_least(1)),
        "sigma0": (FLOAT, 0.0, None),  # homogeneous isotropic stress (tension > 0)
    },
    "noise": {
        "kT": (FLOAT, REQUIRED, _nonneg),
        "D": (FLOAT, 1.0, _positive),
        "D_f": (FLOAT, 1.0, _positive),
        "L": (FLOAT, None, _positive),    # None: L = D (fluctuation-dissipation)
        "L_f": (FLOAT, None, _positive),  # None: L_f = D_f
    },
    "domain": {
        "n": (GRID, REQUIRED, _grid),
        "spacing": (FLOAT, 1.0, _positive),
        "length": (LENGTHS, None, _lengths),   # box [L_x, L_y]; None: n * spacing
    },
    "run": {
        "method": (STR, "spectral", _one_of("spectral", "mesh")),
        "dt": (FLOAT, REQUIRED, _positive),
        "steps": (INT, REQUIRED, _nonneg),
        "equilibrate": (INT, 0, _nonneg),
        "sample_every": (INT, 1, _at_least(1)),
        "block_samples": (INT, 10, _at_least(1)),
        "seed": (INT, 1, _nonneg),
        "stream": (INT, 0, _nonneg),               # independent stream of the same seed
        "initial": (STR, "flat", _one_of("flat", "harmonic")),  # initial fields
        "threads": (INT, 1, _at_least(1)),
        "snapshot_every": (INT, 0, _nonneg),       # 0: no field snapshots
        "checkpoint_seconds": (FLOAT, 600.0, _positive),  # checkpoint by wall time
        "checkpoint_steps": (INT, 0, _nonneg),     # and every N steps (0: by time only)
        "check_every": (INT, 100, _at_least(1)),   # blow-up test interval (steps)
    },
    "barostat": {
        "target": (FLOAT, 0.0, None),
        "tau": (FLOAT, 10.0, _positive),
    },
    "spectral": {
        "dealias": (STR, "2x", _one_of("2x", "3/2", "none")),
        "nonlinear": (BOOL, True, None),
        "order": (INT, 2, _one_of(1, 2)),
        "slaved_phonons": (BOOL, True, None),
        "planner": (STR, "estimate", _one_of("estimate", "measure", "patient")),
    },
    "acceleration": {  # present = Fourier-accelerated Langevin dynamics (DESIGN 4.1)
        "max_factor": (FLOAT, None, _at_least(1)),  # cap on a(q); None: no cap
        "inplane": (BOOL, True, None),               # accelerate u
        "flexural": (BOOL, True, None),              # accelerate f
        # default "measured": with bare factors the explicit nonlinear terms are stiff at
        # small q at kT/kappa ~ 1 (docs/validation/acceleration.md)
        "reference": (STR, "measured", _one_of("bare", "measured")),
    },
    "mesh": {
        "C2": (FLOAT, 0.0, _nonneg),
        "force": (STR, "conservative", _one_of("conservative", "paper")),
        "integrator": (STR, "baoab", _one_of("baoab", "euler")),
    },
}
OPTIONAL_SECTIONS = {"barostat", "acceleration", "spectral", "mesh"}


class Section:
    """Read-only attribute access to one validated section."""

    def __init__(self, name, values):
        self._name, self._values = name, MappingProxyType(dict(values))

    def __getattr__(self, key):
        try:
            return self._values[key]
        except KeyError:
            raise AttributeError(f"[{self._name}] has no key {key!r}") from None

    def as_dict(self):
        return dict(self._values)

    def __repr__(self):
        return f"Section({self._name!r}, {dict(self._values)!r})"


@dataclass(frozen=True)
class Scene:
    text: str
    model: Section
    noise: Section
    domain: Section
    run: Section
    spectral: Section
    mesh: Section
    barostat: Section | None = None
    acceleration: Section | None = None
    present: frozenset = field(default_factory=frozenset)

    # --- derived quantities both solvers use -------------------------------------------
    @property
    def L(self):
        return self.noise.D if self.noise.L is None else self.noise.L

    @property
    def L_f(self):
        return self.noise.D_f if self.noise.L_f is None else self.noise.L_f

    @property
    def lam_continuum(self):
        """Continuum lam of the scene: a mesh's C2 adds 8 C2 (DESIGN 3.4)."""
        extra = 8.0 * self.mesh.C2 if self.run.method == "mesh" else 0.0
        return self.model.lam + extra

    @property
    def box_lengths(self):
        """Periodic box (L_x, L_y) of the reference state: the mesh's is fixed by its
        lattice, (n_x, n_y sqrt(3)/2); a spectral grid's is [domain] length or n * spacing."""
        nx, ny = self.domain.n
        if self.run.method == "mesh":
            return (float(nx), ny * MESH_ROW_HEIGHT)
        if self.domain.length is not None:
            return self.domain.length
        return (nx * self.domain.spacing, ny * self.domain.spacing)

    @property
    def grid_spacing(self):
        """(h_x, h_y): spectral grid steps, or the mesh's column step and row height."""
        (lx, ly), (nx, ny) = self.box_lengths, self.domain.n
        return (lx / nx, ly / ny)

    @property
    def has_odd(self):
        return self.model.K_odd != 0.0 or self.model.A_odd != 0.0

    def to_dict(self):
        """Plain TOML-like data (None dropped, tuples as lists) of the sections given."""
        names = [s for s in SCHEMA if s in self.present or s in ("model", "noise",
                                                                  "domain", "run")]
        return {s: {k: list(v) if isinstance(v, tuple) else v
                    for k, v in getattr(self, s).as_dict().items() if v is not None}
                for s in names}

    def with_run(self, **overrides):
        """A copy with [run] keys overridden (command-line --steps, --seed), validated."""
        data = self.to_dict()
        for k, v in overrides.items():
            if v is not None:
                data["run"][k] = v
        return build_scene(data, text=self.text + _override_comment(overrides))


def _override_comment(overrides):
    set_ = {k: v for k, v in overrides.items() if v is not None}
    return "" if not set_ else "\n# command-line overrides: " + repr(set_) + "\n"


def _coerce(section, key, kind, value):
    where = f"[{section}] {key}"
    if kind == FLOAT:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SceneError(where, f"must be a number (got {value!r})")
        value = float(value)
        if not math.isfinite(value):
            raise SceneError(where, f"must be finite (got {value!r})")
        return value
    if kind == INT:
        if isinstance(value, bool) or not isinstance(value, int):
            raise SceneError(where, f"must be an integer (got {value!r})")
        return value
    if kind == BOOL:
        if not isinstance(value, bool):
            raise SceneError(where, f"must be true or false (got {value!r})")
        return value
    if kind == STR:
        if not isinstance(value, str):
            raise SceneError(where, f"must be a string (got {value!r})")
        return value
    if kind == GRID:
        if not isinstance(value, list) or any(isinstance(v, bool) or not isinstance(v, int)
                                              for v in value):
            raise SceneError(where, f"must be a list of two integers (got {value!r})")
        return tuple(value)
    if kind == LENGTHS:
        if not isinstance(value, list) or any(
                isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
                for v in value):
            raise SceneError(where, f"must be a list of two finite numbers (got {value!r})")
        return tuple(float(v) for v in value)
    raise AssertionError(kind)


def _section(name, raw):
    schema = SCHEMA[name]
    if not isinstance(raw, dict):
        raise SceneError(f"[{name}]", "must be a table")
    for key in raw:
        if key not in schema:
            raise SceneError(f"[{name}] {key}",
                             f"unknown key (allowed: {', '.join(schema)})")
    values = {}
    for key, (kind, default, check) in schema.items():
        if key not in raw:
            if default is REQUIRED:
                raise SceneError(f"[{name}] {key}", "required key is missing")
            values[key] = default
            continue
        v = _coerce(name, key, kind, raw[key])
        problem = check(v) if check else None
        if problem:
            raise SceneError(f"[{name}] {key}", f"{problem} (got {raw[key]!r})")
        values[key] = v
    return Section(name, values)


def build_scene(data: dict, text: str = "") -> Scene:
    for name in data:
        if name not in SCHEMA:
            raise SceneError(f"[{name}]", f"unknown section (allowed: {', '.join(SCHEMA)})")
    for name in ("model", "noise", "domain", "run"):
        if name not in data:
            raise SceneError(f"[{name}]", "required section is missing")
    secs = {name: _section(name, data.get(name, {})) for name in SCHEMA}
    scene = Scene(text=text, model=secs["model"], noise=secs["noise"], domain=secs["domain"],
                  run=secs["run"], spectral=secs["spectral"], mesh=secs["mesh"],
                  barostat=secs["barostat"] if "barostat" in data else None,
                  acceleration=secs["acceleration"] if "acceleration" in data else None,
                  present=frozenset(data))
    _check_physics(scene)
    return scene


def _check_physics(scene: Scene):
    m = scene.model
    problem = stability_violation(scene.lam_continuum, m.mu, m.K_odd, m.A_odd)
    if problem:
        keys = "[model] K_odd/A_odd" if scene.has_odd else "[model] lam/mu"
        raise SceneError(keys, "unstable linear in-plane operator: " + problem)
    if scene.run.method == "mesh":
        if m.codim != 1:
            raise SceneError("[model] codim", "the mesh method supports codim = 1 only")
        if scene.domain.spacing != 1.0:
            raise SceneError("[domain] spacing", "the mesh lattice spacing is 1")
        given, box = scene.domain.length, scene.box_lengths
        if given is not None and any(abs(g - b) > 1e-9 * b for g, b in zip(given, box)):
            raise SceneError("[domain] length", "a mesh's box is fixed by its lattice: "
                             f"[{box[0]!r}, {box[1]!r}] for n = {list(scene.domain.n)} "
                             f"(got {list(given)})")
        if m.sigma0 != 0.0:
            raise SceneError("[model] sigma0", "the mesh method has no homogeneous stress; "
                             "use [barostat] target")
    if (scene.run.method == "spectral" and scene.domain.length is not None
            and scene.domain.spacing != 1.0):
        raise SceneError("[domain] length", "give length or spacing, not both")
    acc = scene.acceleration
    if acc is not None and acc.reference == "measured" and (
            scene.noise.kT <= 0 or scene.run.equilibrate < 8 * scene.run.sample_every):
        raise SceneError("[acceleration] reference", "'measured' needs kT > 0 and [run] "
                         "equilibrate >= 8 sample_every (it measures the spectra in the "
                         "second half of each of 4 equilibration stages)")
    if scene.barostat is not None and scene.run.method == "spectral" and not (
            scene.spectral.nonlinear):
        raise SceneError("[barostat]", "a barostat needs the nonlinear coupling "
                         "([spectral] nonlinear = true)")


def parse_scene(text: str) -> Scene:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SceneError("TOML", str(err)) from None
    return build_scene(data, text=text)


def load_scene(path) -> Scene:
    try:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
    except OSError as err:
        raise SceneError(str(path), f"cannot read scene file ({err.strerror})") from None
    return parse_scene(text)
