"""oddmem: thermally fluctuating membranes with odd elastic moduli.

From Python (docs/api.md):

    import oddmem
    scene = oddmem.Scene.default().replace({"noise.kT": 0.5})
    result = oddmem.run(scene, "out.h5")        # the file `oddmem run` writes
    oddmem.fit(result), oddmem.theory(scene), oddmem.compare("a.h5", "b.h5")

Layout (imports point one way, top to bottom; docs/api.md): the core (`oddmem.scene`,
`errors`, `linear`, `moduli`, `rng`, `limits`, and `oddmem.methods`, the registry that
refers to the methods by name), the run file (`oddmem.store`), the methods (`spectral`,
`mesh`), the run (`oddmem.solvers`, `oddmem.driver`), the analysis (`compare.measure`,
`fit`, `agreement`, ...), the reports (`compare.reports`, `plots`, `paper`) and the
applications: this package's Python API (`oddmem.api`), the command lines (`oddmem.cli`,
`compare.commands`), `oddmem.sweep` and `oddmem.export`. Because this package imports
compare, `compare`, `mesh` and `spectral` import it first.
"""
from .version import __version__
from .api import RunFile, compare, fit, fit_asymptotic, open_run, run, theory  # noqa: E402
from .errors import (InputError, Interrupted, NumericalFailure, OddmemError,  # noqa: E402
                     RunFileError, StorageError)
from .scene import Scene, SceneError  # noqa: E402

__all__ = ["Scene", "SceneError", "run", "open_run", "RunFile", "theory", "fit",
           "fit_asymptotic", "compare",
           "OddmemError", "InputError", "NumericalFailure", "Interrupted", "RunFileError",
           "StorageError", "__version__"]
