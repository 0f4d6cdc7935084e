"""The one scalar root solver of the package: Newton's method with implicit-function-theorem gradients.

Every root the simulation needs is of a monotone scalar residual with a good starting point: the specific volume
on an isotherm and the temperature on an isentrope (`hpsjax.gas`, in log variables), the cylinder pressure of the
orifice-damper network and the pressure drop across damper 2 in series with valve 3 (`hpsjax.strut`). A fixed
number of Newton steps (no convergence test, so the iteration count is static and the solve vmaps and jits
without a while loop) runs inside `jax.lax.custom_root`, which differentiates the root by the implicit-function
theorem, dx/dθ = -(∂r/∂x)^(-1) ∂r/∂θ, instead of through the iterations: exact gradients at the cost of one
derivative of the residual, and no gradient of the unconverged early steps.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def newton_root(residual, x0, iterations: int):
    """Root of the scalar (elementwise) `residual(x)` by `iterations` Newton steps from `x0`.

    Args:
        residual: a function of x with residual(root) = 0, elementwise over x's shape, monotone near the root.
        x0: the starting point (array).
        iterations: the number of Newton steps (static).

    Returns:
        The root, differentiable in whatever `residual` closes over by the implicit-function theorem.
    """

    def newton(f, start):
        def step(_, x):
            r, dr = jax.jvp(f, (x,), (jnp.ones_like(x),))
            return x - r / dr

        return jax.lax.fori_loop(0, iterations, step, start)

    # the tangent solve of a scalar (elementwise) residual: divide by its derivative
    return jax.lax.custom_root(residual, x0, newton, lambda g, y: y / g(jnp.ones_like(y)))
