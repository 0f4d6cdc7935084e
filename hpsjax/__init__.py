"""hpsjax: differentiable hydropneumatic suspension simulation in JAX.

The library never changes JAX's global configuration. For the float64 accuracy the validation figures assume,
enable it in your entry point before using hpsjax::

    import jax
    jax.config.update("jax_enable_x64", True)

The `hpsjax` command line, the scripts in `optimise/` and `experiments/` and the test suite all do so.
"""

__version__ = "0.1.0"

from hpsjax import gas  # noqa: E402

__all__ = ["__version__", "gas"]
