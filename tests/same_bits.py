"""The one bit-for-bit comparison of two evaluations the tests make."""

from __future__ import annotations

from dataclasses import fields

import numpy as np

from gacar.simulator import Evaluation


def assert_same(a: Evaluation, b: Evaluation) -> None:
    """Every field of ``a`` and ``b`` the same, bit for bit: arrays of the same dtype,
    shape and bytes (NaN equal to NaN, -0.0 told from 0.0), and a recording (poses, rays,
    outputs and their lengths) present in both or in neither."""
    for f in fields(Evaluation):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if x is None or y is None:
            assert x is None and y is None, f.name
        elif isinstance(x, np.ndarray):
            assert isinstance(y, np.ndarray), f.name
            assert (x.dtype, x.shape) == (y.dtype, y.shape), f.name
            bits = [np.ascontiguousarray(v).view(np.uint8) for v in (x, y)]
            np.testing.assert_array_equal(*bits, err_msg=f.name)
        else:
            assert type(x) is type(y) and x == y, f.name
