"""Fast row-wise JSON encoding of recorded arrays, exact for float64 (the JSON channels)."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np


class JsonRows:
    """Row-wise JSON encoder for float fields followed by bool fields.

    Each row is formatted with one ``%`` on a precompiled template (``repr`` of Python floats:
    the shortest text that reads back to the same float64), several times faster than
    ``json.dumps`` of a dict. Rows with a non-finite value take the slow path, which writes
    ``null`` there (NaN and Infinity are not JSON).
    """

    def __init__(self, fields: list[tuple[str, np.ndarray]]):
        fields = [(k, np.asarray(a)) for k, a in fields]
        floats = [(k, a) for k, a in fields if a.dtype != bool]
        bools = [(k, a) for k, a in fields if a.dtype == bool]
        if [k for k, _ in fields] != [k for k, _ in floats + bools]:
            raise ValueError("bool fields must come after the float fields")
        n = len(fields[0][1])
        self.fields = fields
        parts = [
            f'"{k}":' + ("%r" if a.ndim == 1 else "[" + ",".join(["%r"] * a.shape[1]) + "]")
            for k, a in floats
        ]
        self.template = "{" + ",".join(parts)
        if floats:
            F = np.concatenate([a.reshape(n, -1).astype(float) for _, a in floats], axis=1)
            self.rows = [tuple(r) for r in F.tolist()]
            self.bad = set(np.flatnonzero(~np.isfinite(F).all(axis=1)).tolist())
        else:
            self.rows, self.bad = [()] * n, set()
        lead = "," if floats and bools else ""
        pieces = [self._bool_texts(k, a) for k, a in bools]
        self.tails = [lead + ",".join(p) + "}" for p in zip(*pieces, strict=True)] or ["}"] * n

    @staticmethod
    def _bool_texts(key: str, a: np.ndarray) -> list[str]:
        """``"key":[true,false,...]`` per row, through a table of the distinct rows."""
        a2 = a.reshape(len(a), -1)
        code = (a2.astype(np.int64) << np.arange(a2.shape[1])).sum(axis=1).tolist()
        width = a2.shape[1]
        table = {
            c: f'"{key}":['
            + ",".join("true" if c >> j & 1 else "false" for j in range(width))
            + "]"
            for c in set(code)
        }
        return [table[c] for c in code]

    def encode(self, k: int) -> bytes:
        """Row ``k`` as UTF-8 JSON."""
        if k in self.bad:
            return self._slow(k)
        return (self.template % self.rows[k] + self.tails[k]).encode()

    def _slow(self, k: int) -> bytes:
        def clean(v: Any) -> Any:
            if isinstance(v, list):
                return [clean(x) for x in v]
            return v if isinstance(v, bool) or math.isfinite(v) else None

        obj = {name: clean(a[k].tolist()) for name, a in self.fields}
        return json.dumps(obj, separators=(",", ":"), allow_nan=False).encode()
