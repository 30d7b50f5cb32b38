"""packed_scan must give exactly what lax.scan gives: same tree, shapes, dtypes, values."""

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.solvers.scan import packed_scan


def test_packed_scan_round_trips_every_leaf_exactly():
    def f(c, x):
        c = c * 1.5 + x
        out = {"v": jnp.stack([c, jnp.sin(c)]), "flag": c > 2.0, "count": jnp.asarray(jnp.floor(c), jnp.int32),
               "m": jnp.outer(jnp.arange(3.0), jnp.array([c, -c])), "nested": (c, jnp.int64(7))}
        return c, out

    xs = jnp.linspace(-1.0, 1.0, 9)
    c_ref, ref = jax.lax.scan(f, 0.3, xs)
    c, got = jax.jit(lambda xs: packed_scan(f, 0.3, xs))(xs)
    assert float(c) == float(c_ref)
    assert jax.tree_util.tree_structure(got) == jax.tree_util.tree_structure(ref)
    for a, b in zip(jax.tree_util.tree_leaves(got), jax.tree_util.tree_leaves(ref), strict=True):
        assert a.shape == b.shape and a.dtype == b.dtype
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
