"""Steering XLA:CPU's kernel fusion: a value shared by several equations is computed once per evaluation.

XLA fuses elementwise operations into kernels by duplicating a *cheap* producer (add, multiply, select, ...)
into every consumer kernel, while an *expensive* producer (a floating-point division, exp, log, ...) with several
consumers is computed once and its result kept in memory (XLA's `InstructionFusion::IsExpensive` and the
CPU backend's duplication rule). In a vehicle's right-hand side a force enters several equations of motion
(the quarter car's strut force drives the body and the wheel, its tyre force the wheel and the outputs), and RK4
combines the stage derivatives in yet other kernels, so XLA evaluated such forces, with all the pressure and
flow arithmetic before them, in up to eight kernels per stage. `jax.lax.optimization_barrier` does not prevent
this on XLA:CPU (jax 0.10.2: the barrier is expanded before fusion; checked in the compiled HLO).

`computed_once(value, positive)` returns `value` bit for bit (a division by exactly 1) but as the result of a
division, so XLA computes it once. Measured on the benchmark's quarter car (docs/PERFORMANCE_NOTES.md).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def computed_once(value, positive):
    """`value`, unchanged, marked for XLA as the result of an expensive operation (see the module docstring).

    value / max(p/p, 1) with p = `positive`: p/p is exactly 1 in IEEE 754 arithmetic for any finite p != 0, and
    x/1 = x exactly, so values (and, through `stop_gradient` on the quotient, derivatives) are unchanged
    (except that XLA:CPU flushes a subnormal result, below 2.2e-308, to zero).
    `positive` must be a *traced* positive, finite quantity, e.g. a mass the simulation takes as an argument:
    XLA folds a constant quotient to 1 and then drops the division by one (the value is still right, only
    computed in several kernels again).

    Args:
        value: any float array.
        positive: a float scalar or array broadcasting with `value`, finite and nonzero.
    """
    # max(p/p, 1) = 1: the max keeps XLA from rewriting x/(p/p) as (x p)/p, which rounds (and overflows)
    one = jax.lax.stop_gradient(jnp.maximum(positive / positive, 1.0))
    return value / one
