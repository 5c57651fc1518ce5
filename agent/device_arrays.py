"""Host arrays onto the device without a compiled conversion.

``jnp.asarray`` of a NumPy array runs a small jitted operation (a staging copy, or the
dtype's conversion) the first time for each shape and dtype in a process: lowered, then
read from the compilation cache, a few milliseconds each, 18 of them while the agent was
built. NumPy's conversion and ``jax.device_put`` give the same array (NumPy rounds float64
to float32 to nearest even, as XLA does) without one.
"""

from __future__ import annotations

import jax
import numpy as np


def to_device(values, dtype=None) -> jax.Array:
    """``values`` (a NumPy array, a list, a scalar) as a device array of ``dtype`` (default: its own)."""
    return jax.device_put(np.asarray(values, dtype=dtype))
