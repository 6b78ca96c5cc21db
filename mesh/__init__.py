"""mesh: the triangular-mesh method (DESIGN.md), served by the core through
`mesh.method`.

mesh builds on oddmem, and the oddmem package (its Python API) reaches `mesh.probe`
through compare's lattice corrections: `oddmem` is imported here first, so that its
chain of imports completes before any mesh module runs, whichever module a process
imports first."""
import oddmem  # noqa: F401
