"""`hpsjax._fusion.computed_once`: the value and its derivatives unchanged, the division kept by XLA."""

import jax
import jax.numpy as jnp
import numpy as np

from hpsjax._fusion import computed_once


def test_computed_once_is_the_identity_bit_for_bit_with_its_derivatives():
    rng = np.random.default_rng(7)
    x = rng.standard_normal(1000) * 10.0 ** rng.uniform(-300, 300, 1000)
    x = np.concatenate([x, [0.0, -0.0, np.inf, -np.inf, 1e-300]])
    p = 10.0 ** rng.uniform(-300, 300, x.size)  # any positive, finite scale
    out = np.asarray(jax.jit(computed_once)(x, p))
    assert np.array_equal(out, x) and np.array_equal(np.signbit(out), np.signbit(x))
    # (a subnormal value may come back as 0: XLA:CPU's division flushes subnormals, as its other kernels may)
    f = lambda v, q: jnp.sum(jnp.sin(computed_once(v, q)) * v)  # noqa: E731
    g = lambda v, q: jnp.sum(jnp.sin(v) * v)  # noqa: E731
    v, q = jnp.linspace(-2.0, 2.0, 11), jnp.full(11, 1234.5)
    for transform in (jax.grad, lambda h: jax.jacfwd(h, argnums=(0, 1))):
        np.testing.assert_array_equal(
            np.asarray(jax.tree_util.tree_leaves(transform(f)(v, q))[0]),
            np.asarray(jax.tree_util.tree_leaves(transform(g)(v, q))[0]),
        )
    # no derivative with respect to the scale
    assert float(jnp.max(jnp.abs(jax.grad(lambda q: jnp.sum(computed_once(v, q)))(q)))) == 0.0


def test_computed_once_survives_compilation_with_a_traced_scale():
    """The mechanism's premise: with a traced scale XLA keeps the division (with a constant one it folds it)."""

    def shared(x, p):
        y = computed_once(x * x + 3.0 * x, p)
        return jnp.stack([y * 2.0, y + 1.0, y * y])

    x = jnp.linspace(0.0, 1.0, 64)
    traced = jax.jit(shared).lower(x, jnp.asarray(2.0)).compile().as_text()
    assert " divide(" in traced
    constant = jax.jit(lambda x: shared(x, 2.0)).lower(x).compile().as_text()
    assert " divide(" not in constant
