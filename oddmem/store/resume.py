"""What a resume (and a sweep rerun) may change, and what a sweep finds on disk: the
[run] keys RERUN_MAY_CHANGE, the scene comparison of a resume, the values a run file can
store, and the status probe of a point's file."""
from __future__ import annotations

import os

import h5py

from ..errors import SceneMismatch
from ..scene import SCHEMA, SceneError, parse_scene
from .atomic import prev_name
from .attrs import _attr

# [run] keys a resume (and a sweep rerun) may change: they cannot change the physics.
# `steps` may grow (extend a run) or shrink (finish it at once: a run never goes back).
RERUN_MAY_CHANGE = frozenset({"steps", "threads", "checkpoint_seconds", "checkpoint_steps",
                              "check_every"})
UINT64_LIMIT = 2 ** 64


def check_storable(scene):
    """Refuse, before anything is written, scene values a run file cannot hold."""
    for key in ("seed", "stream"):
        value = getattr(scene.run, key)
        if not 0 <= value < UINT64_LIMIT:
            raise SceneError(f"[run] {key}", f"must be < 2**64 (got {value})")


def _resolved(scene):
    """{(section, key): value} of every section the scene has, defaults filled in (an
    optional section that is absent is absent: a [barostat] changes the ensemble)."""
    values = {}
    for name in SCHEMA:
        section = getattr(scene, name, None)
        if section is None:
            continue
        values[(name, None)] = "present"
        for key, value in section.as_dict().items():
            values[(name, key)] = value
    return values


def rerun_invariant(scene):
    """{(section, key): value} of the scene (defaults filled in) without the [run] keys
    in RERUN_MAY_CHANGE: what a resume and a sweep rerun must find unchanged."""
    return {(section, key): value for (section, key), value in _resolved(scene).items()
            if not (section == "run" and key in RERUN_MAY_CHANGE)}


def scene_differences(stored_text, scene):
    """The keys (as '[section] key' with both values) in which `scene` differs from the
    scene text stored in a run file, ignoring RERUN_MAY_CHANGE. Parsed scenes are
    compared, not text."""
    try:
        old = rerun_invariant(parse_scene(stored_text))
    except SceneError as err:
        return [f"the file's scene is not valid now ({err})"]
    new = rerun_invariant(scene)
    diffs = []
    for section, key in sorted(set(old) | set(new), key=lambda k: (k[0], k[1] or "")):
        a, b = old.get((section, key), "absent"), new.get((section, key), "absent")
        if a == b:
            continue
        diffs.append(f"[{section}]" + (f" {key}" if key else "") + f" {a!r} -> {b!r}")
    return diffs


def check_resume_scene(path, stored_text, scene):
    """Raise SceneMismatch (exit 2) naming the keys if `scene` cannot continue the file."""
    diffs = scene_differences(stored_text, scene)
    if diffs:
        raise SceneMismatch(f"{path}: --resume with another scene: {'; '.join(diffs)} "
                            "(run it to a new --out, or use the file's scene)")


def run_status(path):
    """'missing', 'damaged', or the file's status attribute ('running', 'done', ...)
    with steps_done, for deciding what a sweep must (re)run."""
    if not os.path.exists(path) and not os.path.exists(prev_name(path)):
        return {"status": "missing", "steps_done": 0}
    for candidate in (str(path), prev_name(path)):
        try:
            with h5py.File(candidate, "r") as f:
                return {"status": str(_attr(f.attrs.get("status", "running"))),
                        "steps_done": int(f.attrs.get("steps_done", 0)),
                        "scene": str(_attr(f.attrs["scene"])),
                        "wall_seconds": float(f.attrs.get("wall_seconds", 0.0)),
                        "message": str(_attr(f.attrs.get("message", ""))),
                        "file": candidate}
        except Exception:  # unreadable: try the previous commit
            continue
    return {"status": "damaged", "steps_done": 0}
