"""Exponent fits below q_th: eta (C_ff), eta_u (C_u1u1) and theta (C_u1u2 ~ q^-theta).

`rules`: what the fits share (the automatic window, the tension rule, the zero-tension
check, the exponent bounds, the inputs that come from a run); `single`: the fits of one
run (`fit_exponents`, `oddmem fit`); `checks`: what a run's fit measured besides its
exponents (relaxation times, half-to-half change, systematics); `odd_ratio`: the slope
of the odd ratio odd^R / mu^R (`fit_odd_ratio`, `oddmem fit`); `crossover`: the
asymptotic exponent of a running modulus from several runs (`fit_crossover`,
`asymptotic_exponents`); `master`: the
master-curve fits of a figure's data sets (`fit_master`, `oddmem paper`). The names
below are the public ones of rules, single, odd_ratio, crossover and master.
"""
from .crossover import CrossoverFit, asymptotic_exponents, fit_crossover
from .master import (AMPLITUDES, DEFAULT_AMPLITUDE, MASTER_OBSERVABLES, RUN_MISFIT_P,
                     fit_master, master_set, moving_block_indices)
from .odd_ratio import fit_odd_ratio
from .rules import (AT_BOUND_RTOL, BOUNDED_PARAMETER, DEFAULT_MODEL, EXPONENT_BOUNDS,
                    LATTICE_TOL, MIN_POINTS, MODELS, N_BOOT, WINDOW_FRACTION,
                    ZERO_PRESSURE_Z, auto_window, bound_reached, fit_inputs,
                    lattice_window_end, not_checked_reason, resolve_tension,
                    window_rule_text, zero_tension_check)
from .single import FitResult, bound_warnings, fit_exponents, fitted_curves

__all__ = [
    "AMPLITUDES", "DEFAULT_AMPLITUDE", "MASTER_OBSERVABLES", "RUN_MISFIT_P", "fit_master",
    "master_set", "moving_block_indices",
    "AT_BOUND_RTOL", "BOUNDED_PARAMETER", "DEFAULT_MODEL", "EXPONENT_BOUNDS", "LATTICE_TOL",
    "MIN_POINTS", "MODELS", "N_BOOT", "WINDOW_FRACTION", "ZERO_PRESSURE_Z", "auto_window",
    "bound_reached", "fit_inputs", "lattice_window_end", "not_checked_reason",
    "resolve_tension", "window_rule_text", "zero_tension_check",
    "FitResult", "bound_warnings", "fit_exponents", "fitted_curves", "fit_odd_ratio",
    "CrossoverFit", "asymptotic_exponents", "fit_crossover",
]
