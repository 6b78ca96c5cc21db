"""oddmem as a library: the immutable Scene, the one validation step, the
Python API against the command line (same files, same --json keys, exceptions for exit
codes), the run file's labelled spectra, the one harmonic-curve function, and a module
graph without cycles."""
from __future__ import annotations

import ast
import graphlib
import json
import os
import pickle
import subprocess
import sys
import tomllib
from pathlib import Path

import h5py
import numpy as np
import pytest

import oddmem
from oddmem import solvers
from oddmem.cli import main
from oddmem.errors import InputError, exit_code_for
from oddmem.jsonsafe import dumps
from oddmem.scene import SceneError, build_scene, parse_scene
from tests.scenes import BASE, variant

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("oddmem", "spectral", "mesh", "compare")


# --- Scene ---------------------------------------------------------------------------
def test_scenes_and_their_sections_are_immutable():
    scene = oddmem.Scene.default()
    with pytest.raises(AttributeError, match="immutable"):
        scene.noise.kT = 2.0
    with pytest.raises(AttributeError, match="immutable"):
        scene.noise = None
    with pytest.raises(AttributeError):
        del scene.run.dt
    with pytest.raises(AttributeError, match="immutable"):
        scene.text = ""
    assert scene.noise.kT == 1.0


def test_to_toml_is_canonical_and_round_trips():
    for scene in (oddmem.Scene.default(), variant("mesh", {"mesh.C2": 0.25}),
                  BASE.replace({"domain.length": [10.0, 12.5], "model.sigma0": 0.3})):
        text = scene.to_toml()
        assert parse_scene(text) == scene and parse_scene(text).to_toml() == text
        assert oddmem.Scene.from_toml(text) == scene
    # the order in which changes are given does not change the text
    a = BASE.replace({"noise.kT": 0.5, "model.K_odd": 0.2})
    b = BASE.replace({"model.K_odd": 0.2}).replace({"noise.kT": 0.5})
    assert a.to_toml() == b.to_toml() and a == b and hash(a) == hash(b)
    assert a != BASE
    # a table written out with its defaults is the same scene, with the same text
    spelled = parse_scene(BASE.to_toml() + "[spectral]\norder = 2\n[mesh]\n")
    assert spelled == BASE and spelled.to_toml() == BASE.to_toml()
    assert "[spectral]" in BASE.replace({"spectral.order": 1}).to_toml()
    assert "[barostat]" in BASE.replace({"barostat": {}}).to_toml()


def test_from_toml_reads_a_file_or_text_and_keeps_the_file_text(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("# my scene\n" + BASE.to_toml())
    from_file, from_path = oddmem.Scene.from_toml(str(path)), oddmem.Scene.from_toml(path)
    assert from_file == from_path == BASE
    assert from_file.text.startswith("# my scene")   # the run file stores the user's text
    with pytest.raises(SceneError, match="cannot read"):
        oddmem.Scene.from_toml(tmp_path / "missing.toml")
    named = tmp_path / "kT=0.1.toml"   # a file name with '=' is still a file
    named.write_text(BASE.to_toml())
    assert oddmem.Scene.from_toml(str(named)) == BASE
    assert oddmem.api.as_scene(str(named)) == BASE


def test_replace_validates_names_unknown_keys_and_removes_tables():
    s = oddmem.Scene.default().replace({"noise.kT": 0.5, "domain.n": [64, 64]})
    assert s.noise.kT == 0.5 and s.domain.n == (64, 64)
    assert oddmem.Scene.default().noise.kT == 1.0            # the original is unchanged
    assert s.barostat is not None and s.replace({"barostat": None}).barostat is None
    assert BASE.replace({"barostat": {"tau": 3.0}}).barostat.tau == 3.0
    assert BASE.replace({"noise.L": 2.0}).replace({"noise.L": None}) == BASE
    for changes, key in (({"noise.kt": 1.0}, "[noise] kt"), ({"nose.kT": 1.0}, "nose.kT"),
                         ({"domain.n": [5, 5]}, "[domain] n"), ({"run": None}, "[run]"),
                         ({"model.kappa": -1.0}, "[model] kappa")):
        with pytest.raises(SceneError, match=key.replace("[", r"\[").replace("]", r"\]")):
            BASE.replace(changes)


def test_scene_built_in_python_stores_canonical_toml_and_pickles():
    scene = build_scene(BASE.to_dict())
    assert scene.text == BASE.to_toml() and parse_scene(scene.text) == BASE
    assert pickle.loads(pickle.dumps(scene)) == scene


# --- validation before any solver ------------------------------------------------------
def test_validate_refuses_a_mesh_dt_above_the_lattice_limit_before_writing(tmp_path):
    """Just above the exact linear limit of the 8 x 8 lattice (0.04896 at kappa = D_f = 1,
    lam = mu = 1) is refused with the key named, as SceneError (exit 2) before anything
    is written; just below it passes, with no warning at kT = 0 (at finite temperature
    oddmem.limits warns from 0.7x the linear limit: docs/validation/dt_warning.md)."""
    scene = variant("mesh", {"run.dt": 0.0505})
    with pytest.raises(SceneError, match=r"\[run\] dt: 0.0505 exceeds"):
        solvers.validate(scene)
    out = tmp_path / "too_fast.h5"
    with pytest.raises(SceneError) as err:
        oddmem.run(scene, out, progress=False)
    assert exit_code_for(err.value) == 2 and not os.listdir(tmp_path)
    assert solvers.validate(variant("mesh", {"run.dt": 0.0455, "noise.kT": 0.0})).lines == ()


def test_validate_returns_the_measured_limit_warnings_of_a_spectral_scene():
    hot = BASE.replace({"model.lam": 20.0, "model.mu": 20.0, "noise.kT": 1.0,
                        "run.dt": 0.05})
    checked = solvers.validate(hot)
    assert any("exceeds the measured stability limit" in w for w in checked.warnings)
    assert solvers.validate(BASE).lines == ()


def test_run_file_pressure_is_the_mean_of_the_sampled_pressures(tmp_path):
    """Spectral, kT = 0, flat start, sigma0 = 0.3, barostat target 0.1, tau = 1: the
    sampled pressure after step n is exactly P_n = target + (-sigma0 - target)
    exp(-(n - 1) dt / tau) (the barostat's exact relaxation, tests/spectral/test_barostat),
    so the file's /spectra pressure must be their mean over the samples n = 2, 4, ..."""
    scene = BASE.replace({"noise.kT": 0.0, "model.sigma0": 0.3,
                          "barostat": {"target": 0.1, "tau": 1.0}})
    r = oddmem.run(scene, tmp_path / "p.h5", progress=False)
    n = np.arange(2, 201, 2)
    expected = 0.1 + (-0.3 - 0.1) * np.exp(-(n - 1) * 0.02 / 1.0)
    assert r.pressure == pytest.approx(expected.mean(), rel=1e-9, abs=1e-12)


# --- the API is the command line -------------------------------------------------------
def _spectra_and_state(path):
    with h5py.File(path) as f:
        out = {name: f[name][...] for name in ("spectra/ff", "spectra/uu", "spectra/blocks/ff",
                                                "spectra/blocks/uu")}
        out.update({"checkpoint/" + k: f["checkpoint"][k][...] for k in f["checkpoint"]})
        return out, str(f.attrs["scene"]), f["spectra"].attrs["pressure"]


@pytest.fixture(scope="module")
def tense_run(tmp_path_factory):
    """A spectral run with sigma0 != 0 made by oddmem.run and by `oddmem run`."""
    tmp = tmp_path_factory.mktemp("api")
    scene = BASE.replace({"model.sigma0": 0.4, "noise.L": 1.5, "run.steps": 400})
    (tmp / "s.toml").write_text(scene.to_toml())
    result = oddmem.run(scene, tmp / "api.h5", progress=False)
    assert main(["run", str(tmp / "s.toml"), "--out", str(tmp / "cli.h5"), "--quiet"]) == 0
    return scene, result, tmp


def test_api_run_writes_the_same_file_as_the_cli(tense_run):
    scene, result, tmp = tense_run
    (a, scene_a, p_a), (b, scene_b, p_b) = (_spectra_and_state(tmp / n)
                                            for n in ("api.h5", "cli.h5"))
    assert scene_a == scene_b == scene.to_toml()
    assert sorted(a) == sorted(b) and p_a == p_b
    for name in a:
        assert np.array_equal(a[name], b[name]), name
    assert result.steps_done == 400 and result.status == "done" and result.scene == scene


def test_open_run_gives_arrays_provenance_and_labelled_data(tense_run):
    scene, r, tmp = tense_run
    nx, ny = scene.domain.n
    assert r.spectra["ff"].shape == (ny, nx) and r.blocks["uu"].shape == (20, ny, nx, 2, 2)
    assert r.q.shape == (ny, nx) and r.q[0, 1] == pytest.approx(2 * np.pi / nx)
    assert r.area == 64.0 and r.n_samples == 200 and np.isfinite(r.pressure)
    assert r.provenance["versions"]["numpy"] == np.__version__
    assert r.provenance["rng"]["entropy"] == 5 and r.provenance["seed"] == 5
    ds = r.to_xarray()
    assert ds["ff"].dims == ("qy", "qx") and ds["uu"].dims == ("qy", "qx", "i", "j")
    assert ds["blocks_ff"].dims == ("block", "qy", "qx")
    assert np.array_equal(ds["ff"].values, r.spectra["ff"])
    assert ds["ff"].attrs["units"] == "length^2" and ds["qx"].attrs["units"] == "1/length"
    with pytest.raises(InputError, match="not a complete oddmem run file"):
        h5py.File(tmp / "other.h5", "w").close()
        oddmem.open_run(tmp / "other.h5")


def test_run_file_has_dimension_scales_that_h5netcdf_reads(tense_run):
    import xarray as xr
    _, r, tmp = tense_run
    ds = xr.open_dataset(tmp / "api.h5", group="spectra", engine="h5netcdf",
                         phony_dims="access")
    assert ds["ff"].dims == ("qy", "qx") and ds["uu"].dims == ("qy", "qx", "i", "j")
    assert np.array_equal(ds["qx"].values, r.qx)
    assert "description" in ds["ff"].attrs and ds["uu"].attrs["units"] == "length^2"
    ds.close()


def _keys(x):
    """The nested key structure of a JSON-like object."""
    if isinstance(x, dict):
        return {k: _keys(v) for k, v in x.items()}
    return None


def _cli_json(capsys, *argv):
    capsys.readouterr()
    code = main([*argv, "--json"])
    return code, json.loads(capsys.readouterr().out)


def test_theory_fit_compare_return_the_objects_behind_json(tense_run, capsys):
    scene, r, tmp = tense_run
    theory = oddmem.theory(scene)
    code, cli = _cli_json(capsys, "theory", str(tmp / "s.toml"))
    assert code == 0 and _keys(theory) == _keys(cli)
    assert cli["harmonic"]["ff"] == pytest.approx(list(theory["harmonic"]["ff"]))
    fit = oddmem.fit(r)
    code, cli = _cli_json(capsys, "fit", str(tmp / "api.h5"))
    assert code == 0 and _keys(fit) == _keys(cli)
    assert dumps(fit) == json.dumps(cli)   # from the RunFile here, from its path in the CLI
    rep = oddmem.compare(r, tmp / "cli.h5")
    code, cli = _cli_json(capsys, "compare", str(tmp / "api.h5"), str(tmp / "cli.h5"))
    assert code == (0 if rep["agree"] else 1) and _keys(rep) == _keys(cli)
    assert rep["agree"]   # the same file twice


def test_version_and_theory_of_a_shipped_scene(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert stop.value.code == 0 and capsys.readouterr().out.strip() == f"oddmem {version}"
    assert main(["theory", "default"]) == 0
    assert "l_th" in capsys.readouterr().out
    assert oddmem.theory("default")["moduli"]["lam"] == 20.0


# --- one harmonic-curve function ---------------------------------------------------------
def test_harmonic_curves_equal_the_closed_forms_with_tension(tense_run):
    """ff = kT L_f / (area D_f (kappa q^4 + sigma0 q^2)) and the in-plane (q, 0) cuts of
    scipy's Lyapunov solve, sigma0 = 0.4 and L = 1.5 != D; theory, plot and --show use it."""
    from compare import commands
    from compare.theory import harmonic_curves, inplane_lyapunov
    from oddmem.moduli import Moduli
    m = Moduli(3.0, 1.2, 0.7, K_odd=0.4, A_odd=-0.3, kT=0.8, D=1.1, D_f=0.9, L=1.5,
               L_f=0.6, sigma0=0.25)
    q, area = np.array([0.1, 0.5, 1.7]), 37.0
    h = harmonic_curves(q, m, area)
    np.testing.assert_allclose(h["ff"], 0.8 * 0.6 / (area * 0.9 * (0.7 * q ** 4
                                                                    + 0.25 * q ** 2)),
                               rtol=1e-14)
    S = inplane_lyapunov(q, 0 * q, 3.0, 1.2, 0.4, -0.3, 0.8, 1.1, 1.5, area)
    for key, (i, j) in (("u1u1", (0, 0)), ("u1u2", (0, 1)), ("u2u2", (1, 1))):
        np.testing.assert_allclose(h[key], S[:, i, j], rtol=1e-10)
    # the three users of the curves carry sigma0 (the plot's copy used to drop it)
    scene, r, _ = tense_run
    ms = Moduli.from_scene(scene)
    assert ms.sigma0 == 0.4
    entry = commands.plot_entry(r.path)["harmonic"]
    np.testing.assert_allclose(entry["ff"], harmonic_curves(entry["q"], ms, r.area)["ff"])
    th = oddmem.theory(scene)["harmonic"]
    np.testing.assert_allclose(th["ff"], 0.1 * 1.0 / (64.0 * (th["q"] ** 4
                                                             + 0.4 * th["q"] ** 2)))


# --- imports point one way -----------------------------------------------------------------
# The only libraries a function may import on use (optional, or heavy and needed by one
# command); every other import, of the project or not, is at module level.
LAZY_LIBRARIES = ("matplotlib", "distributed", "meshio", "xarray", "emcee")
# Bottom to top; a name stands for the module and everything under it.
LAYERS = (
    ("core", ("oddmem.version", "oddmem.errors", "oddmem.scene", "oddmem.scene_keys",
              "oddmem.linear", "oddmem.moduli", "oddmem.rng", "oddmem.limits",
              "oddmem.jsonsafe", "oddmem.methods", "oddmem.acceleration",
              "oddmem.counter_noise", "oddmem.paths")),
    ("run file", ("oddmem.store",)),
    ("methods", ("spectral", "mesh")),
    ("run", ("oddmem.solvers", "oddmem.driver")),
    ("analysis", ("compare.measure", "compare.loader", "compare.theory", "compare.rg",
                  "compare.lattice", "compare.fit", "compare.agreement", "compare.synthetic",
                  "compare.kappa_shells")),
    ("reports", ("compare.reports", "compare.plots", "compare.paper", "compare.paper_plots")),
    ("app", ("oddmem.api", "oddmem.cli", "oddmem.sweep", "oddmem.export",
             "compare.commands", "compare.paper_commands")),
)
FACADE = "oddmem"                          # the package: re-exports oddmem.api (app layer)
BUILDS_ON_FACADE = ("compare", "mesh", "spectral")   # their __init__: `import oddmem`


def _modules():
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = path
    return out


def _import_nodes(tree):
    """(node, in_function) of every import statement; in_function: inside a def or
    lambda (it runs on call, not at import)."""
    def walk(node, inside):
        for child in ast.iter_child_nodes(node):
            deeper = inside or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef,
                                                  ast.Lambda))
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                yield child, inside
            yield from walk(child, deeper)
    return walk(tree, False)


def _targets(node, package, modules):
    """Absolute dotted names of the modules an import statement loads, one per name:
    `from P import n` loads P.n if that is a project module, else P (whose body defines
    n); the __init__ of an enclosing package, which Python runs first, is no edge."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    base = node.module or ""
    if node.level:
        anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
        base = ".".join(anchor + ([base] if base else []))
    return [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base
            for a in node.names]


def _import_statements(name, path, modules):
    """(targets, in_function, line) of every import statement of module `name`."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node, inside in _import_nodes(ast.parse(path.read_text())):
        yield _targets(node, package, modules), inside, node.lineno


def _imports(name, path, modules, top_level):
    """Project modules that `name` imports (top_level: the imports that run at import
    time; else every import, function bodies included)."""
    return {t for targets, inside, _ in _import_statements(name, path, modules)
            if not (top_level and inside) for t in targets if t in modules and t != name}


def _layer(name):
    """Index in LAYERS of a module (the longest entry that names it or a package above it)."""
    if name == FACADE:
        return len(LAYERS) - 1
    found = [(len(e), i) for i, (_, entries) in enumerate(LAYERS) for e in entries
             if name == e or name.startswith(e + ".")]
    assert found, f"{name} is in no layer of tests/test_api.py's LAYERS"
    return max(found)[1]


def test_function_level_imports_are_only_the_named_heavy_libraries():
    """An import inside a function runs on call: it hides an edge of the module graph
    (a cycle, an import of a higher layer) and the import's failure until then. Only the
    libraries of LAZY_LIBRARIES are imported on use; nothing is imported by computed
    name except the registry's "module:attr" references (oddmem.methods)."""
    modules = _modules()
    lazy, dynamic = [], []
    for name, path in modules.items():
        for targets, inside, line in _import_statements(name, path, modules):
            if inside and not all(t.split(".")[0] in LAZY_LIBRARIES for t in targets):
                lazy.append(f"{path.relative_to(ROOT)}:{line} {' '.join(targets)}")
        calls = {n.func.attr if isinstance(n.func, ast.Attribute) else n.func.id
                 for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, ast.Call)
                 and isinstance(n.func, (ast.Attribute, ast.Name))}
        if calls & {"__import__", "import_module"} and name != "oddmem.methods":
            dynamic.append(name)
    assert not lazy, lazy
    assert not dynamic, dynamic
    # the walk sees what it guards: the allowed ones, and an import in a nested def
    assert ("matplotlib", True) in {(t[0], i) for t, i, _ in _import_statements(
        "compare.agreement", modules["compare.agreement"], modules)}
    tree = ast.parse("def f():\n    def g():\n        import os\nimport sys\n")
    assert [(n.names[0].name, i) for n, i in _import_nodes(tree)] == [("os", True),
                                                                      ("sys", False)]


def test_module_graph_is_acyclic_and_solvers_stay_in_their_layer():
    """Every import (module level and in functions) is an edge of the module graph,
    which has no cycle, and points down the layers of LAYERS: core (the scene, errors,
    the closed forms, the registry that names the methods) <- run file (oddmem.store:
    nothing in it knows a method) <- methods (spectral, mesh: never each other; mesh's
    fold summary reads a run file) <- run (validate, build, run loop) <- analysis
    (compare's measurements, fits, agreement; the lattice corrections use mesh.probe)
    <- reports (compare's reports and figures) <- app (oddmem.api and the oddmem package
    that re-exports it, the command lines, sweep, export). A module imports its own layer
    or lower ones. Not edges: the implicit import of an enclosing package's __init__
    (Python runs it first); the __init__ of compare, mesh and spectral imports only the
    oddmem package (so that its chain completes first, see the fresh-process test below)
    and nothing imports those three by name."""
    modules = _modules()
    graph = {n: _imports(n, p, modules, top_level=True) for n, p in modules.items()}
    # the graph is real (relative imports resolved) and a cycle in it would be caught
    assert {"oddmem.scene", "oddmem.errors"} <= graph["oddmem.api"]
    assert {"compare.measure", "compare.fit"} <= graph["compare.reports"]
    assert "oddmem.version" in graph["oddmem.store.provenance"]  # from ..version import
    with pytest.raises(graphlib.CycleError):
        list(graphlib.TopologicalSorter(dict(graph, **{"oddmem.errors": {"oddmem.api"}}))
             .static_order())
    list(graphlib.TopologicalSorter(graph).static_order())  # CycleError on a cycle
    everything = {n: _imports(n, p, modules, top_level=False) for n, p in modules.items()}
    list(graphlib.TopologicalSorter(everything).static_order())
    above = ("compare", "oddmem.cli", "oddmem.api", "oddmem.sweep")
    for name, deps in everything.items():
        top = name.split(".")[0]
        if top in ("spectral", "mesh"):
            other = "mesh" if top == "spectral" else "spectral"
            bad = {d for d in deps if d.split(".")[0] == other or d.startswith(above)}
            assert not bad, (name, bad)
    assert "mesh.probe" not in everything["mesh.solver"]
    assert "oddmem.cli" not in everything["oddmem.sweep"]
    for core in ("oddmem.scene", "oddmem.solvers", "oddmem.driver", "oddmem.store",
                 "oddmem.moduli", "oddmem.jsonsafe", "oddmem.limits"):
        assert not {d for d in graph[core] if d.startswith(above)}, core
    # the layers
    for name in BUILDS_ON_FACADE:
        assert everything[name] == {FACADE}, name
    upward = [(n, d) for n, deps in everything.items() if n not in BUILDS_ON_FACADE
              for d in deps if d in BUILDS_ON_FACADE or _layer(d) > _layer(n)]
    assert not upward, upward
    assert _layer("compare.fit.master") == _layer("compare.measure") < _layer("oddmem.api")
    assert {"compare.reports", "compare.agreement"} <= everything["oddmem.api"]


# Third-party modules are loaded before the fork (they hold no project module); each
# child then imports one project module first.
FIRST_IMPORT = r"""
import importlib, os, sys, traceback
preload, project, names = sys.argv[1].split(), sys.argv[2].split(), sys.argv[3:]
for lib in preload:
    importlib.import_module(lib)
loaded = [m for m in sys.modules if m.split(".")[0] in project]
assert not loaded, loaded
failed = []
for name in names:
    pid = os.fork()
    if pid == 0:
        try:
            importlib.import_module(name)
        except BaseException:
            traceback.print_exc()
            os._exit(1)
        os._exit(0)
    if os.waitpid(pid, 0)[1]:
        failed.append(name)
print(" ".join(failed))
"""


def test_every_module_imports_first_in_a_fresh_process():
    """Each module of oddmem/, compare/, mesh/ and spectral/ imports as the first project
    import of a process: the oddmem package imports compare (through oddmem.api), so a
    compare or mesh module imported first must not be reached again, half initialised,
    by that chain (compare, mesh and spectral import the oddmem package first)."""
    modules = _modules()
    preload = sorted({t for n, p in modules.items() for targets, inside, _ in
                      _import_statements(n, p, modules) if not inside for t in targets
                      if t.split(".")[0] not in PACKAGES + ("__future__",)
                      and t.split(".")[0] not in sys.stdlib_module_names})
    assert "scipy.optimize" in preload and "matplotlib.pyplot" in preload
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    done = subprocess.run([sys.executable, "-c", FIRST_IMPORT, " ".join(preload),
                           " ".join(PACKAGES), *modules], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.split() == [], done.stderr[-3000:]
