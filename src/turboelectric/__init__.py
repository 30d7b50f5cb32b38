"""turboelectric: dynamic simulation and control design of turboelectric aircraft propulsion.

Layers, lowest first (a layer imports only those above it in this list):
gas → maps → components → electrical → systems → solvers → control → studies (and validation,
the independent truth model beside them) → report → cli.
JAX runs in 64-bit: engine residuals need more than single precision to reach 1e-8.
"""

import jax

jax.config.update("jax_enable_x64", True)

__version__ = "0.1.0"


def use_compilation_cache(folder) -> None:
    """Keep compiled XLA programs in `folder` (created if missing) and load them from there
    when the same program is asked for again: in a later run, and in the same run after
    `report.writer.release_memory` dropped the in-memory copies between stages (a stage
    that shares a program with an earlier one then loads it in well under a second
    instead of compiling it for tens). Programs that compile in under a second are not
    kept: loading them would cost about as much."""
    import os  # noqa: PLC0415

    os.makedirs(folder, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(folder))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)

