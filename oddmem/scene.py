"""The scene: one TOML file that fully specifies a run (DESIGN.md 4.1).

`Scene.from_toml(path_or_text)` (or `load_scene(path)` / `parse_scene(text)`) and
`build_scene(dict)` parse and validate once; every problem raises `SceneError` whose
message names the key and the violated condition. The command line turns it into exit
code 2 before anything is written. Scenes are immutable; `scene.replace({...})` derives
a validated variant and `scene.to_toml()` gives its canonical text.
"""
from __future__ import annotations

import json
import math
import os
import re
import tomllib
from collections.abc import Mapping
from types import MappingProxyType

import numpy as np

from .errors import SceneError
from .linear import stability_violation
from .methods import REGISTRY, method_of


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
REQUIRED = object()

# section -> key -> (type, default, check): the sections every method reads; each
# registered method adds its own section (oddmem.methods.Method.schema), see SCHEMA
CORE_SCHEMA = {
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
        "method": (STR, "spectral", None),   # one of the registered methods (SCHEMA)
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
    "acceleration": {  # present = Fourier-accelerated Langevin dynamics (DESIGN 4.1)
        "max_factor": (FLOAT, None, _at_least(1)),  # cap on a(q); None: no cap
        "inplane": (BOOL, True, None),               # accelerate u
        "flexural": (BOOL, True, None),              # accelerate f
        # default "measured": with bare factors the explicit nonlinear terms are stiff at
        # small q at kT/kappa ~ 1 (docs/validation/acceleration.md)
        "reference": (STR, "measured", _one_of("bare", "measured")),
    },
}


class Schema(Mapping):
    """section -> key -> (type, default, check) of every scene: CORE_SCHEMA, with
    `[run] method` one of the registered methods, then each registered method's own
    section (`oddmem.methods`), in registration order. A live view: a method given to
    `oddmem.methods.register` is in it from then on."""

    def _tables(self):
        run = dict(CORE_SCHEMA["run"])
        run["method"] = (STR, "spectral", _one_of(*REGISTRY))
        tables = dict(CORE_SCHEMA, run=run)
        tables.update((name, method.schema) for name, method in REGISTRY.items())
        return tables

    def __getitem__(self, name):
        return self._tables()[name]

    def __iter__(self):
        return iter(self._tables())

    def __len__(self):
        return len(self._tables())


SCHEMA = Schema()


class Section:
    """Read-only attribute access to one validated section (`scene.noise.kT`)."""

    __slots__ = ("_name", "_values")

    def __init__(self, name, values):
        object.__setattr__(self, "_name", name)
        object.__setattr__(self, "_values", MappingProxyType(dict(values)))

    def __getattr__(self, key):
        try:
            return self._values[key]
        except KeyError:
            raise AttributeError(f"[{self._name}] has no key {key!r}") from None

    def __setattr__(self, key, value):
        raise AttributeError(f"scenes are immutable: use scene.replace("
                             f"{{'{self._name}.{key}': ...}}) for a variant")

    def __delattr__(self, key):
        self.__setattr__(key, None)

    def __eq__(self, other):
        return (isinstance(other, Section) and self._name == other._name
                and dict(self._values) == dict(other._values))

    def __hash__(self):
        return hash((self._name, tuple(sorted(self._values.items()))))

    def as_dict(self):
        return dict(self._values)

    def __repr__(self):
        return f"Section({self._name!r}, {dict(self._values)!r})"


REQUIRED_SECTIONS = ("model", "noise", "domain", "run")
# optional sections whose presence is itself a setting (absent: scene.<name> is None):
# [barostat] present = zero-pressure ensemble, [acceleration] present = Fourier-
# accelerated dynamics (DESIGN 6; a name without a SCHEMA entry is ignored).
# The other optional sections are always there with their defaults.
TOGGLE_SECTIONS = ("barostat", "acceleration")


class Scene:
    """One validated, immutable scene (DESIGN 4.1).

    Build it with `Scene.from_toml(path_or_text)`, `Scene.default()` or `build_scene(dict)`;
    derive variants with `scene.replace({"noise.kT": 0.5})`. Sections read as attributes
    (`scene.model.kappa`); a toggle section that is absent (`[barostat]`) reads as None.
    `text` is the TOML the scene came from (a parsed file's own text, comments included)
    or its canonical `to_toml()` for scenes built or derived in Python; it is what the run
    file stores, so `parse_scene(scene.text) == scene` always. Equality compares values.
    """

    __slots__ = ("text", "_sections", "present")

    def __init__(self, sections, present, text=None):
        object.__setattr__(self, "_sections", MappingProxyType(dict(sections)))
        object.__setattr__(self, "present", frozenset(present))
        object.__setattr__(self, "text", self.to_toml() if text is None else text)

    def __getattr__(self, name):
        if name.startswith("_") or name not in self._sections:
            raise AttributeError(f"Scene has no attribute {name!r}")
        if name in TOGGLE_SECTIONS and name not in self.present:
            return None
        return self._sections[name]

    def __setattr__(self, key, value):
        raise AttributeError("scenes are immutable: use scene.replace({...}) for a variant")

    def __delattr__(self, key):
        self.__setattr__(key, None)

    def __eq__(self, other):
        return isinstance(other, Scene) and self.to_dict() == other.to_dict()

    def __hash__(self):
        return hash(self.to_toml())

    def __repr__(self):
        return f"Scene.from_toml({self.to_toml()!r})"

    def __reduce__(self):  # dask sends scenes to workers: rebuild from the text, validated
        return (parse_scene, (self.text,))

    # --- construction ----------------------------------------------------------------------
    @classmethod
    def from_toml(cls, source):
        """A scene from a TOML file (an os.PathLike, or a string naming an existing file)
        or from TOML text (any other string with a newline or an '=', or bytes: UTF-8
        text). TypeError for anything else (an int is not read as a file descriptor)."""
        if isinstance(source, (bytes, bytearray)):
            return parse_scene(_decoded(bytes(source), "TOML text"))
        if isinstance(source, str):
            if not os.path.exists(source) and ("\n" in source or "=" in source):
                return parse_scene(source)
        elif not isinstance(source, os.PathLike):
            raise TypeError("Scene.from_toml expects a path, TOML text (str) or UTF-8 "
                            f"bytes, got {type(source).__name__}")
        return load_scene(source)

    @classmethod
    def default(cls):
        """The shipped default scene (oddmem/scenes/default.toml)."""
        return load_scene(shipped_scene_path("default"))

    def replace(self, changes=None, **section_changes):
        """A new validated scene with `changes` applied: {"section.key": value} sets a key
        (None: back to its default), {"section": None} removes an optional table,
        {"section": {...}} replaces a whole table. Unknown keys raise SceneError."""
        data = self.to_dict()
        for path, value in dict(changes or {}, **section_changes).items():
            _apply_change(data, path, value)
        return build_scene(data)

    # --- derived quantities both solvers use -------------------------------------------
    @property
    def L(self):
        """In-plane noise strength, <eta_u eta_u> = 2 L kT (DESIGN 3.1): [noise] L, or D
        where omitted (fluctuation-dissipation)."""
        return self.noise.D if self.noise.L is None else self.noise.L

    @property
    def L_f(self):
        """Flexural noise strength, <eta_f eta_f> = 2 L_f kT (DESIGN 3.1): [noise] L_f, or
        D_f where omitted (fluctuation-dissipation)."""
        return self.noise.D_f if self.noise.L_f is None else self.noise.L_f

    @property
    def lam_continuum(self):
        """Continuum lam of the scene: [model] lam plus its method's `lam_shift` (a
        mesh's C2 adds 8 C2, DESIGN 3.4)."""
        return self.model.lam + method_of(self).lam_shift(self)

    @property
    def box_lengths(self):
        """Periodic box (L_x, L_y) of the reference state: the method's own where it
        fixes one (`box_lengths` hook: the mesh's lattice, (n_x, n_y sqrt(3)/2)), else
        [domain] length or n * spacing."""
        nx, ny = self.domain.n
        fixed = method_of(self).box_lengths(self)
        if fixed is not None:
            return fixed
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
        """Whether the sheet has an odd modulus (K_odd or A_odd non-zero)."""
        return self.model.K_odd != 0.0 or self.model.A_odd != 0.0

    # --- output ----------------------------------------------------------------------------
    def to_dict(self):
        """Canonical TOML data: the required sections, the toggle sections given, and the
        other optional sections where they differ from their defaults (None dropped,
        tuples as lists), in the schema's section and key order. Scenes with equal values
        give equal data, whether or not a default table was written out."""
        names = [s for s in self._sections if s in REQUIRED_SECTIONS
                 or (s in self.present if s in TOGGLE_SECTIONS else not self._is_default(s))]
        return {s: {k: list(v) if isinstance(v, tuple) else v
                    for k, v in self._sections[s].as_dict().items() if v is not None}
                for s in names}

    def _is_default(self, name):
        values, schema = self._sections[name].as_dict(), SCHEMA.get(name, {})
        return all(values.get(k) == default for k, (_, default, _) in schema.items())

    def to_toml(self, header=""):
        """Canonical TOML text: every set key of every given section, in schema order
        (`parse_scene(scene.to_toml()) == scene`; equal scenes give equal text)."""
        return toml_text(self.to_dict(), header)

    def with_run(self, **overrides):
        """A copy with [run] keys overridden (command-line --steps, --seed; None: keep).
        Its text is the scene's own, comments kept, with the overridden values written
        into its [run] table and a comment naming the overrides appended
        (`text_with_overrides`), so the run file's text still reproduces the run."""
        changes = {k: v for k, v in overrides.items()
                   if v is not None and v != getattr(self.run, k)}
        if not changes:
            return self
        scene = self.replace({f"run.{k}": v for k, v in changes.items()})
        return parse_scene(text_with_overrides(self, scene, changes))


def _apply_change(data, path, value):
    section, _, key = path.partition(".")
    if section not in SCHEMA:
        raise SceneError(path, f"unknown section (allowed: {', '.join(SCHEMA)})")
    if not key:
        if value is None:
            if section in REQUIRED_SECTIONS:
                raise SceneError(f"[{section}]", "a required section cannot be removed")
            data.pop(section, None)
        elif isinstance(value, dict):
            data[section] = {}
            for k, v in value.items():
                _apply_change(data, f"{section}.{k}", v)
        else:
            raise SceneError(path, "a section is set with a dict (or None to remove it)")
        return
    if key not in SCHEMA[section]:
        raise SceneError(f"[{section}] {key}",
                         f"unknown key (allowed: {', '.join(SCHEMA[section])})")
    table = data.setdefault(section, {})
    if value is None:
        table.pop(key, None)
    else:
        table[key] = list(value) if isinstance(value, tuple) else value


BOM = "\ufeff"  # UTF-8 byte-order mark, written by some editors
RUN_TABLE_HEADER = re.compile(r"\s*\[\s*run\s*\]\s*(#.*)?$")
TABLE_HEADER = re.compile(r"\s*\[")


def _set_run_keys(text, changes):
    """`text` with each [run] key of `changes` set on its own line in the [run] table
    (its line replaced, or added after the header); None where the text has no plain
    [run] table header."""
    lines = text.splitlines()
    start = next((i for i, line in enumerate(lines) if RUN_TABLE_HEADER.match(line)), None)
    if start is None:
        return None
    stop = next((i for i in range(start + 1, len(lines)) if TABLE_HEADER.match(lines[i])),
                len(lines))
    for key, value in changes.items():
        line = f"{key} = {toml_value(value)}"
        at = next((i for i in range(start + 1, stop)
                   if re.match(rf"\s*{key}\s*=", lines[i])), None)
        if at is None:
            lines.insert(start + 1, line)
            stop += 1
        else:
            lines[at] = line
    return "\n".join(lines) + "\n"


def text_with_overrides(scene, changed, changes):
    """The text of `changed` (= `scene` with the [run] keys `changes` overridden on the
    command line): `scene.text` with those values set in its [run] table, comments
    kept, and a comment block naming the overrides and the file's values appended. If
    the text cannot be edited that way (no plain [run] table), the canonical text of
    `changed` followed by the original text as a comment. Either text parses to
    `changed`."""
    said = ", ".join(f"{k} = {toml_value(v)} (the file: {toml_value(getattr(scene.run, k))})"
                     for k, v in changes.items())
    note = f"\n# command-line overrides of [run]: {said}\n"
    edited = _set_run_keys(scene.text, changes)
    if edited is not None:
        try:
            if parse_scene(edited + note) == changed:
                return edited + note
        except SceneError:
            pass
    original = "".join(f"# {line}\n" for line in scene.text.splitlines())
    return changed.to_toml() + note + "# the scene as given:\n" + original


def toml_value(v):
    """One TOML value (scalars and lists; floats by repr: exact round trip)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def toml_text(data, header=""):
    """TOML text of scene-like data {section: {key: scalar or list}}."""
    lines = [f"# {line}" for line in header.splitlines()]
    for section, table in data.items():
        lines += [""] if lines else []
        lines.append(f"[{section}]")
        lines += [f"{k} = {toml_value(v)}" for k, v in table.items() if v is not None]
    return "\n".join(lines) + "\n"


def shipped_scene_path(name):
    """Path of a scene shipped with oddmem (oddmem/scenes/NAME.toml), or None."""
    path = os.path.join(os.path.dirname(__file__), "scenes", f"{name}.toml")
    return path if os.path.exists(path) else None


def scene_path(name):
    """A scene file, or the name of a scene shipped with oddmem (`default`)."""
    if os.path.exists(name):
        return name
    return shipped_scene_path(name) or name


def _plain(value):
    """numpy scalars and arrays (np.int64(100), np.float32, np.arange) as the Python
    numbers and lists a scene holds; other values unchanged."""
    if isinstance(value, (np.generic, np.ndarray)):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def _coerce(section, key, kind, value):
    where = f"[{section}] {key}"
    value = _plain(value)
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


def build_scene(data: dict, text: str | None = None) -> Scene:
    """Validate scene data {section: {key: value}}; text None stores the canonical TOML."""
    for name in data:
        if name not in SCHEMA:
            raise SceneError(f"[{name}]", f"unknown section (allowed: {', '.join(SCHEMA)})")
    for name in REQUIRED_SECTIONS:
        if name not in data:
            raise SceneError(f"[{name}]", "required section is missing")
    secs = {name: _section(name, data.get(name, {})) for name in SCHEMA}
    scene = Scene(secs, present=data, text=text)
    _check_physics(scene)
    return scene


def _check_physics(scene: Scene):
    m = scene.model
    problem = stability_violation(scene.lam_continuum, m.mu, m.K_odd, m.A_odd)
    if problem:
        keys = "[model] K_odd/A_odd" if scene.has_odd else "[model] lam/mu"
        raise SceneError(keys, "unstable linear in-plane operator: " + problem)
    _check_bulk_modulus(scene)
    method_of(scene).check(scene)
    acc = scene.acceleration
    if acc is not None and acc.reference == "measured" and (
            scene.noise.kT <= 0 or scene.run.equilibrate < 8 * scene.run.sample_every):
        raise SceneError("[acceleration] reference", "'measured' needs kT > 0 and [run] "
                         "equilibrate >= 8 sample_every (it measures the spectra in the "
                         "second half of each of 4 equilibration stages)")


def _check_bulk_modulus(scene: Scene):
    """Refuse a non-positive 2-D bulk modulus lam + mu (mesh: lam + 8 C2 + mu; the
    method's `lam_shift`) wherever
    the flexural coupling is on. There the FvK coupling is unstable: the stiffness that
    slaved in-plane modes oppose to the Gaussian curvature, Y = 4 mu (lam + mu) /
    (lam + 2 mu) (with odd moduli Y_odd = 4 (mu^2 + K^2)(lam + mu) / (mu (lam + 2 mu)
    + K^2 + A K), docs/theory.md section 2), is <= 0, and so is the barostat's response
    2 (lam + mu) of the box. Only the linear spectral equations (`[spectral] nonlinear =
    false`, no barostat), where u and f decouple, may run there (odd-stabilized auxetic
    sheets, lam + 2 mu < 0; the method's `decoupled`)."""
    bulk = scene.lam_continuum + scene.model.mu
    if bulk > 0:
        return
    method = method_of(scene)
    if method.decoupled(scene) and scene.barostat is None:
        return
    shift = f" + {method.lam_shift_text}" if method.lam_shift_text else ""
    lam = f"lam{shift} + mu"
    raise SceneError("[model] lam/mu", f"the 2-D bulk modulus {lam} = {bulk:g} must be > 0: "
                     "at or below 0 the FvK coupling (Young modulus Y = 4 mu (lam + mu) / "
                     "(lam + 2 mu) <= 0) and the box are unstable; only the linear "
                     "spectral equations ([spectral] nonlinear = false, no [barostat]) "
                     "may run there")


def parse_scene(text: str) -> Scene:
    text = text.removeprefix(BOM)  # an editor's byte-order mark is not TOML
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SceneError("TOML", str(err)) from None
    return build_scene(data, text=text)


def read_scene_text(path) -> str:
    """The text of a scene file; SceneError naming the file if it cannot be read or is
    not UTF-8 text (a binary file, an HDF5 run file given by mistake)."""
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as err:
        raise SceneError(str(path), f"cannot read scene file ({err.strerror})") from None
    return _decoded(raw, str(path))


def _decoded(raw, what):
    """UTF-8 bytes as text, without a leading byte-order mark; SceneError naming `what`
    (a file, or 'TOML text') if they are not UTF-8."""
    try:
        return raw.decode("utf-8").removeprefix(BOM)
    except UnicodeDecodeError as err:
        raise SceneError(what, "not a TOML scene file: not UTF-8 text (byte "
                         f"0x{raw[err.start]:02x} at offset {err.start})") from None


def load_scene(path) -> Scene:
    text = read_scene_text(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SceneError(str(path), f"not a valid TOML file ({err})") from None
    return build_scene(data, text=text)
