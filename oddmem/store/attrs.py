"""Attribute values as stored: text, numbers, and other values as `json:` text."""
from __future__ import annotations

import json

import numpy as np


def _attr(v):
    if isinstance(v, (bytes, np.bytes_)):
        v = v.decode()
    if isinstance(v, str) and v.startswith("json:"):
        return json.loads(v[5:])
    if isinstance(v, np.generic):
        return v.item()
    return v


def _encode_attr(v):
    return v if isinstance(v, (int, float, str, bool)) else "json:" + json.dumps(v)
