"""oddmem: thermally fluctuating membranes with odd elastic moduli.

Shared core: the scene model (`oddmem.scene`), the harmonic in-plane theory both solvers
and `compare` use (`oddmem.linear`), the run file (`oddmem.store`), the run loop
(`oddmem.driver`) and the command line (`oddmem.cli`).
"""
__version__ = "0.1.0"
