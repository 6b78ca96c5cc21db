"""spectral: the Fourier (pseudo-spectral) method (DESIGN.md), served by the core
through `spectral.method`.

spectral builds on oddmem: `oddmem` is imported here first (as in `compare` and
`mesh`), so that the oddmem package's chain of imports completes before any spectral
module runs, whichever module a process imports first."""
import oddmem  # noqa: F401
