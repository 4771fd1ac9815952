"""Shared fixtures of the test suite."""
from __future__ import annotations

import os

import matplotlib
import pytest

matplotlib.use("Agg")  # no display on CI machines


@pytest.fixture
def blas_single():
    """Single-threaded BLAS for tests that time or loop over small eigenproblems."""
    from delaystab._linalg import blas_single as _single
    with _single():
        yield


@pytest.fixture
def rng():
    """A seeded generator; tests that draw random systems say their seed through this one."""
    import numpy as np
    return np.random.default_rng(int(os.environ.get("DELAYSTAB_TEST_SEED", "20261217")))


@pytest.fixture
def close_figures():
    """Close every figure a test opened."""
    import matplotlib.pyplot as plt
    yield
    plt.close("all")


@pytest.fixture
def sigint_default():
    """SIGINT raises KeyboardInterrupt in this test even when the suite was started with SIGINT
    ignored (a background job of a non-interactive shell, as CI may start it: Python then keeps
    SIG_IGN and a Ctrl-C test would see nothing)."""
    import signal
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
