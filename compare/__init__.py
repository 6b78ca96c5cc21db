"""compare: the analysis of run files (measure, loader, theory, rg, lattice, fit,
agreement, synthetic), the reports and figures built on it (reports, plots, paper,
paper_plots) and its commands (commands, paper_commands).

compare builds on oddmem, and the oddmem package (its Python API, `oddmem.api`) imports
compare's reports in turn: `oddmem` is imported here first, so that its chain of
imports completes before any compare module runs, whichever module a process imports
first (tests/test_api.py imports each module first in a fresh process)."""
import oddmem  # noqa: F401
