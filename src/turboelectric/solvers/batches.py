"""Host-side assembly of batched calls: lengthening a series with its last entry and
stacking pytrees, in numpy when the data are numpy (eager JAX operations on a run's
inputs each compile a program of their own; a compiled program takes host arrays as
they are)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np


def pad_last(v, n_pad: int):
    """v (leading axis of steps or points) lengthened to n_pad by repeating its last entry;
    numpy in, numpy out, and traceable for JAX arrays."""
    xp = np if isinstance(v, np.ndarray) else jnp
    return xp.concatenate([v, xp.repeat(v[-1:], n_pad - v.shape[0], axis=0)])


def stack(trees):
    """Pytrees of the same structure stacked leaf by leaf along a new leading axis (numpy)."""
    return jax.tree_util.tree_map(lambda *v: np.stack([np.asarray(a) for a in v]), *trees)
