"""Kept programs (solvers.kept): a program compiled once serves every later call of the
same signature, also after JAX's caches are cleared between a run's stages, and a new
signature (shape, dtype, weak type, static argument) gets a program of its own."""

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.solvers.kept import kept


def test_a_kept_program_outlives_clear_caches_and_is_not_traced_again():
    traces = []

    @kept
    @jax.jit
    def f(x):
        traces.append(x.shape)
        return 2.0 * jnp.sin(x)

    x = np.linspace(0.0, 1.0, 5)
    np.testing.assert_allclose(f(jnp.asarray(x)), 2.0 * np.sin(x), rtol=1e-15)
    jax.clear_caches()
    np.testing.assert_allclose(f(jnp.asarray(x + 0.5)), 2.0 * np.sin(x + 0.5), rtol=1e-15)
    assert len(traces) == 1


def test_each_signature_gets_its_own_program():
    traces = []

    @kept
    @jax.jit
    def f(x):
        traces.append(1)
        return x + 1.0

    f(jnp.zeros(3))
    f(jnp.zeros(4))  # shape
    f(jnp.zeros(3, jnp.int32))  # dtype
    f(1.0)  # a Python float is weakly typed ...
    f(jnp.asarray(1.0, float))  # ... a float64 scalar is not
    f(2.0)
    assert len(traces) == 5


def test_static_arguments_are_part_of_the_signature():
    from functools import partial

    @kept
    @partial(jax.jit, static_argnames=("power",))
    def f(x, *, power):
        return x**power

    assert float(f(jnp.asarray(3.0), power=2)) == 9.0
    assert float(f(jnp.asarray(3.0), power=3)) == 27.0


def test_a_prepared_program_serves_the_arrays_of_its_shapes_without_tracing_again():
    """prepare compiles for shapes alone (jax.ShapeDtypeStruct); a later call with numpy
    and strongly typed JAX arrays of those shapes finds that program."""
    traces = []

    @kept
    @jax.jit
    def f(x, n):
        traces.append(1)
        return jnp.cumsum(x) * n

    f.prepare(jax.ShapeDtypeStruct((4,), jnp.float64), jax.ShapeDtypeStruct((), jnp.int32))
    assert traces == [1]
    x = np.arange(4.0)
    np.testing.assert_array_equal(f(x, np.int32(2)), 2.0 * np.cumsum(x))
    np.testing.assert_array_equal(f(jnp.asarray(x), jnp.asarray(3, jnp.int32)), 3.0 * np.cumsum(x))
    assert traces == [1]
    f(x, 2)  # a Python int is weakly typed: another program
    assert traces == [1, 1]
