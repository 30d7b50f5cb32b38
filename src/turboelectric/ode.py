"""One classical Runge-Kutta step over any pytree state, for the models that integrate their
own ODEs with a fixed step (the battery, the detailed electrical model, the PWLM's linear
responses). A bottom-layer module: it imports nothing from turboelectric."""

from __future__ import annotations

import jax


def rk4_step(f, x, dt):
    """x advanced by dt with the classic fourth-order Runge-Kutta rule. f(x, c) is the
    derivative (a pytree like x) at the state x and the fraction c of the step (0, 0.5 or
    1: a model with inputs that move over the step takes them there)."""

    def axpy(h, dx, x):
        return jax.tree_util.tree_map(lambda xi, di: xi + h * di, x, dx)

    k1 = f(x, 0.0)
    k2 = f(axpy(0.5 * dt, k1, x), 0.5)
    k3 = f(axpy(0.5 * dt, k2, x), 0.5)
    k4 = f(axpy(dt, k3, x), 1.0)
    return jax.tree_util.tree_map(lambda xi, a, b, c, d: xi + dt / 6.0 * (a + 2.0 * b + 2.0 * c + d),
                                  x, k1, k2, k3, k4)
