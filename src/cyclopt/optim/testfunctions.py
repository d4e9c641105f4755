"""Standard global-optimisation test functions, vectorised over a batch.

Every function takes ``x : (D,)`` (returns a float) or ``X : (B, D)`` (returns
``(B,)``), so the same function serves a serial, a map-based and a vectorised
evaluation and gives bit-identical values in all three (each row is reduced
on its own along the last axis). Definitions and domains follow Surjanovic &
Bingham's *Virtual Library of Simulation Experiments*; every global minimum is
0.

Examples
--------
>>> import numpy as np
>>> float(rastrigin(np.zeros(3)))
0.0
>>> rosenbrock(np.ones((2, 4))).tolist()
[0.0, 0.0]
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np

__all__ = ["rastrigin", "ackley", "griewank", "rosenbrock", "TestFunction", "TEST_FUNCTIONS", "test_bounds"]


def rastrigin(x):
    """Rastrigin: ``10 D + sum(x² - 10 cos 2πx)``; domain [-5.12, 5.12]^D, min 0 at 0.

    Parameters
    ----------
    x : (D,) or (B, D) array_like

    Returns
    -------
    f : float or (B,) ndarray
    """
    x = np.asarray(x, dtype=float)
    return 10.0 * x.shape[-1] + np.sum(x * x - 10.0 * np.cos(2.0 * np.pi * x), axis=-1)


def ackley(x):
    """Ackley (a=20, b=0.2, c=2π); domain [-32.768, 32.768]^D, min 0 at 0.

    Parameters
    ----------
    x : (D,) or (B, D) array_like

    Returns
    -------
    f : float or (B,) ndarray
    """
    x = np.asarray(x, dtype=float)
    d = x.shape[-1]
    s1 = np.sum(x * x, axis=-1) / d
    s2 = np.sum(np.cos(2.0 * np.pi * x), axis=-1) / d
    return -20.0 * np.exp(-0.2 * np.sqrt(s1)) - np.exp(s2) + 20.0 + np.e


def griewank(x):
    """Griewank: ``sum x²/4000 - prod cos(x_i/√i) + 1``; domain [-600, 600]^D, min 0 at 0.

    Parameters
    ----------
    x : (D,) or (B, D) array_like

    Returns
    -------
    f : float or (B,) ndarray
    """
    x = np.asarray(x, dtype=float)
    i = np.arange(1, x.shape[-1] + 1, dtype=float)
    return np.sum(x * x, axis=-1) / 4000.0 - np.prod(np.cos(x / np.sqrt(i)), axis=-1) + 1.0


def rosenbrock(x):
    """Rosenbrock: ``sum 100 (x_{i+1} - x_i²)² + (1 - x_i)²``; domain [-5, 10]^D, min 0 at 1.

    Parameters
    ----------
    x : (D,) or (B, D) array_like

    Returns
    -------
    f : float or (B,) ndarray
    """
    x = np.asarray(x, dtype=float)
    a = x[..., 1:] - x[..., :-1] ** 2
    b = 1.0 - x[..., :-1]
    return np.sum(100.0 * a * a + b * b, axis=-1)


class TestFunction(NamedTuple):
    """A test function with its usual box ``[lower, upper]^D`` and minimum value."""

    fun: Callable
    lower: float
    upper: float
    fmin: float = 0.0


TestFunction.__test__ = False  # type: ignore[attr-defined]  # not a pytest test class


TEST_FUNCTIONS: dict[str, TestFunction] = {
    "rastrigin": TestFunction(rastrigin, -5.12, 5.12),
    "ackley": TestFunction(ackley, -32.768, 32.768),
    "griewank": TestFunction(griewank, -600.0, 600.0),
    "rosenbrock": TestFunction(rosenbrock, -5.0, 10.0),
}


def test_bounds(name: str, dimension: int) -> np.ndarray:
    """The usual bounds of test function ``name`` in ``dimension`` dimensions.

    Returns
    -------
    bounds : (D, 2) ndarray
        Rows ``(lower, upper)``.

    Examples
    --------
    >>> test_bounds("ackley", 2).tolist()
    [[-32.768, 32.768], [-32.768, 32.768]]
    """
    tf = TEST_FUNCTIONS[name]
    return np.tile([tf.lower, tf.upper], (dimension, 1))


test_bounds.__test__ = False  # type: ignore[attr-defined]
