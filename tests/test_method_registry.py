"""A method is one package and one registry entry: the toy method of tests/toy_method.py,
registered from here, gets its own scene section, checks, dt warning and run summary
through `oddmem.methods`, runs through `oddmem run`, and is gone again after
`unregister`; the core (oddmem/) names no method package, and mesh's probes measure a
static sheet, not the solver they serve. Deterministic; no false alarms."""
from __future__ import annotations

import pytest

from oddmem import methods
from oddmem.cli import main
from oddmem.limits import dt_warning
from oddmem.scene import SceneError, parse_scene
from tests.scenes import BASE, variant
from tests.test_api import _imports, _modules
from tests.toy_method import TOY

TOY_SCENE = BASE.text.replace("[run]\n", '[run]\nmethod = "toy"\n') + "[toy]\nstiffness = 2.0\n"


@pytest.fixture
def toy():
    methods.register(TOY)
    yield TOY
    methods.unregister(TOY.name)


def test_a_registered_method_brings_its_own_section_and_checks(toy):
    scene = parse_scene(TOY_SCENE)
    assert scene.run.method == "toy" and scene.toy.stiffness == 2.0
    assert parse_scene(scene.to_toml()) == scene     # the section round-trips
    with pytest.raises(SceneError, match=r"\[toy\] stiffness: must be > 0"):
        scene.replace({"toy.stiffness": -1.0})
    with pytest.raises(SceneError, match="the toy method has one height field"):
        scene.replace({"model.codim": 2})
    # its dt warning is the one the run prints (oddmem.limits dispatches to it)
    assert dt_warning(scene) is None
    assert "resolves no toy dynamics" in dt_warning(scene.replace({"run.dt": 10.0}))
    # the built-ins keep their sections (a spectral scene has a default [toy] too)
    assert variant("mesh").mesh.C2 == 0.0 and variant().toy.stiffness == 1.0


def test_a_registered_method_runs_from_the_command_line(toy, tmp_path, capsys):
    path = tmp_path / "toy.toml"
    path.write_text(TOY_SCENE)
    assert main(["run", str(path), "--out", str(tmp_path / "toy.h5"), "--quiet"]) == 0
    assert main(["run", str(path), "--out", str(tmp_path / "toy2.h5")]) == 0
    err = capsys.readouterr().err
    assert "oddmem: toy: every mode relaxed exactly" in err   # its run summary


def test_an_unregistered_method_is_refused_and_names_are_not_taken_twice(tmp_path, capsys):
    with pytest.raises(SceneError, match=r"\[run\] method: must be one of 'spectral', "
                       r"'mesh' \(got 'toy'\)"):
        parse_scene(TOY_SCENE.replace("[toy]\nstiffness = 2.0\n", ""))
    with pytest.raises(SceneError, match=r"\[toy\]: unknown section"):
        parse_scene(TOY_SCENE.replace('method = "toy"\n', ""))
    path = tmp_path / "toy.toml"
    path.write_text(TOY_SCENE)
    assert main(["run", str(path), "--out", str(tmp_path / "toy.h5")]) == 2
    methods.register(TOY)
    try:
        with pytest.raises(ValueError, match="already registered"):
            methods.register(TOY)
    finally:
        methods.unregister(TOY.name)
    with pytest.raises(ValueError, match="built-in"):
        methods.unregister("mesh")
    assert list(methods.REGISTRY) == ["spectral", "mesh"]


CORE = "oddmem"
METHOD_PACKAGES = ("spectral", "mesh")


def test_the_core_imports_no_method_package_and_mesh_imports_at_module_level():
    """oddmem/ (core, run loop, API, command line) reaches the methods only through the
    registry's references; within mesh/ every import is at module level (none hidden in
    a function to dodge a cycle), and the probes and the force evaluation they use
    (mesh.probe, mesh.sheet) do not import the solver."""
    modules = _modules()
    everything = {n: _imports(n, p, modules, top_level=False) for n, p in modules.items()}
    top_level = {n: _imports(n, p, modules, top_level=True) for n, p in modules.items()}
    for name, deps in everything.items():
        if name.split(".")[0] == CORE:
            bad = {d for d in deps if d.split(".")[0] in METHOD_PACKAGES}
            assert not bad, (name, bad)
        if name.split(".")[0] == "mesh":
            hidden = {d for d in deps - top_level[name] if d.split(".")[0] == "mesh"}
            assert not hidden, (name, hidden)
    for probe in ("mesh.probe", "mesh.sheet", "mesh.precondition", "mesh.exponential"):
        assert "mesh.solver" not in everything[probe], probe
    assert "mesh.sheet" in top_level["mesh.probe"]
