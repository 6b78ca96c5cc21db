"""The methods a scene's `[run] method` may name: what each one tells the core, and the
registry that maps a name to it (DESIGN 4.2).

A method is one package (`spectral/`, `mesh/`) whose `method.py` defines one `Method`:
its scene section, its scene checks, its dt limit and pre-run warnings, its memory
estimate, its export frames, its end-of-run summary and its compile notice. The core
(`oddmem.scene`, `oddmem.limits`, `oddmem.solvers`, the driver, the export, the command
line) asks the registry, never the method's name:

    BUILTIN = {"spectral": "spectral.method:METHOD", "mesh": "mesh.method:METHOD"}
    REGISTRY[name] -> Method        (a built-in is imported by that reference on first use)
    register(method), unregister(name)   a method defined elsewhere (a plug-in, a test)

The references are strings because the method packages sit above the core (they import
`oddmem.scene` and `oddmem.linear`); this table is the one place in the core that names
them. A `Method`'s heavy parts (the solver class and its compiled kernels) are
references too ("module:attr"), imported when a solver is built, so that parsing a
scene loads no solver.
"""
from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Callable

from .errors import SceneError

BUILTIN = {
    "spectral": "spectral.method:METHOD",
    "mesh": "mesh.method:METHOD",
}


def _nothing(*args):
    return None


def _no_lines(scene):
    return []


def load(ref):
    """The object a "module:attr" reference names (callables pass through)."""
    if not isinstance(ref, str):
        return ref
    module, _, attr = ref.partition(":")
    return getattr(importlib.import_module(module), attr)


@dataclass(frozen=True)
class Method:
    """One `[run] method` and the hooks through which the core serves it.

    Required:
      name            the `[run] method` value, and the name of its scene section
      solver          the `oddmem.solvers.Solver` class, or "module:Class"; called
                      with the validated scene
      memory_bytes    scene -> bytes the solver and the driver will hold (or a
                      "module:function"); checked before anything is allocated

    Its scene section `[name]` (always present, with its defaults):
      schema          key -> (type, default, check) as `oddmem.scene.CORE_SCHEMA`
      section_doc     one line for docs/scene-keys.md
      key_docs        key -> (units, meaning) for every schema key

    Optional hooks (defaults: nothing to say):
      check(scene)           method-specific scene checks at parse time (SceneError)
      check_run(scene)       hard checks before a solver is built (SceneError, exit 2;
                             a dt above an exact limit); may be "module:function"
      dt_limit(scene)        the estimated largest stable dt, or None
      dt_warning(scene)      one line predicting a blow-up, or None
      accuracy_note(scene)   one line on a dt bias, or None
      acceleration_notes(scene)  lines on [acceleration] for this method
      export_frames(scene, snapshots)  (points, cells, point_data) per snapshot
      run_summary(run_path)  one line after `oddmem run`, or None
      warm_up_key(scene)     hashable set-up that a sweep builds once in its parent
                             process (a solver is constructed for it), or None
      compile_seconds        typical first-run compile time (the compile notice)
      lam_shift(scene)       added to [model] lam for the continuum lambda, with
      lam_shift_text         its name in messages ("8 C2")
      box_lengths(scene)     the reference box (L_x, L_y), or None: the grid's own
      decoupled(scene)       True where u and f decouple (the linear equations): the
                             bulk-modulus refusal does not apply without a barostat
    """

    name: str
    solver: object
    memory_bytes: object
    schema: dict = field(default_factory=dict)
    section_doc: str = ""
    key_docs: dict = field(default_factory=dict)
    check: Callable = _nothing
    check_run: object = _nothing
    dt_limit: Callable = _nothing
    dt_warning: Callable = _nothing
    accuracy_note: Callable = _nothing
    acceleration_notes: Callable = _no_lines
    export_frames: Callable | None = None
    run_summary: Callable = _nothing
    warm_up_key: Callable = _nothing
    compile_seconds: float | None = None
    lam_shift: Callable = lambda scene: 0.0
    lam_shift_text: str = ""
    box_lengths: Callable = _nothing
    decoupled: Callable = lambda scene: False

    def solver_class(self):
        return load(self.solver)

    def estimate_memory(self, scene):
        return load(self.memory_bytes)(scene)

    def refuse(self, scene):
        """Run `check_run` (SceneError for a scene the solver must not run)."""
        load(self.check_run)(scene)


class Registry(Mapping):
    """name -> Method, in registration order: the built-ins (imported on first use),
    then those given to `register`."""

    def __init__(self, builtin):
        self._refs = dict(builtin)
        self._loaded = {}

    def __getitem__(self, name):
        if name not in self._loaded:
            method = load(self._refs[name])
            if method.name != name:
                raise ValueError(f"{self._refs[name]} names its method {method.name!r}, "
                                 f"registered as {name!r}")
            self._loaded[name] = method
        return self._loaded[name]

    def __iter__(self):
        return iter(self._refs)

    def __len__(self):
        return len(self._refs)

    def register(self, method):
        if method.name in self._refs:
            raise ValueError(f"a method {method.name!r} is already registered")
        self._refs[method.name] = method
        self._loaded[method.name] = method

    def unregister(self, name):
        if name in BUILTIN:
            raise ValueError(f"{name!r} is a built-in method")
        del self._refs[name]
        self._loaded.pop(name, None)


REGISTRY = Registry(BUILTIN)


def register(method: Method):
    """Make `method` available as `[run] method = "<method.name>"` (and its section
    `[<method.name>]`) to every scene parsed from now on; ValueError if the name is
    taken. `oddmem.run`, the conformance suite (tests/test_conformance.py) and the
    command line then serve it like a built-in."""
    REGISTRY.register(method)


def unregister(name: str):
    """Remove a method given to `register` (the built-ins stay)."""
    REGISTRY.unregister(name)


def method_of(scene) -> Method:
    """The `Method` of scene.run.method (SceneError if none is registered by that name,
    e.g. one unregistered after the scene was parsed)."""
    try:
        return REGISTRY[scene.run.method]
    except KeyError:
        raise SceneError("[run] method", f"unknown method {scene.run.method!r} "
                         f"(registered: {', '.join(REGISTRY)})") from None
