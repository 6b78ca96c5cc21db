"""JSON output of result objects (`--json` of the command line, sweep indexes): the one
place that turns numpy values into JSON."""
from __future__ import annotations

import json
import math

import numpy as np


def jsonable(x):
    """JSON-safe copy: arrays to lists, numpy scalars to Python, nan/inf to None."""
    if isinstance(x, dict):
        return {k: jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


def dumps(x):
    """One line of strict JSON (no NaN) for a result object."""
    return json.dumps(jsonable(x), allow_nan=False)
