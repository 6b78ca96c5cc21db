"""The dt warning of an exponential-in-plane mesh scene ([mesh] inplane = "exponential")
holds dt against the bending limit only: its in-plane linear part is exact, so the
explicit in-plane limit must neither be reported as the limit nor trigger "exceeds"."""
from mesh.limits import mesh_linear_dt_limit
from oddmem.limits import dt_warning

from ..scenes import mesh_variant

# the Fig. 2 K_odd = 285.6 sheet (lam = mu = 20, C2 = 2.88): explicit in-plane limit
# ~0.0052 (even part), bending limit ~0.048
SHEET = dict(n=(12, 12), lam=20.0, mu=20.0, C2=2.88, kappa=1.0, threads=1, K_odd=285.6,
             kT=0.1, dt=0.01)


def test_exponential_scene_is_held_to_the_bending_limit_only():
    """Bug caught: the warning compared an exponential scene's dt with the explicit
    in-plane limit and said the mesh would refuse it (exit 2), which it does not."""
    explicit = mesh_variant(**SHEET)
    exponential = mesh_variant(changes={"mesh.inplane": "exponential"}, **SHEET)
    assert mesh_linear_dt_limit(explicit) < SHEET["dt"] < mesh_linear_dt_limit(exponential)
    assert "exceeds" in (dt_warning(explicit) or "")
    assert "exceeds" not in (dt_warning(exponential) or "")
