"""Test session: float64 everywhere, so finite differences and tight tolerances mean something.

The library never sets global JAX configuration (STYLE.md, item 9); only the tests do.
"""

import jax

jax.config.update("jax_enable_x64", True)
