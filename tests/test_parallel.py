"""Sharding over devices gives the one-device answers: the load Monte Carlo on 4 host devices vs 1 device."""

import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hpsjax import parallel

SCRIPT = Path(__file__).resolve().parents[1] / "experiments" / "montecarlo_loads.py"


def run_montecarlo(tmp_path, devices):
    out = tmp_path / f"montecarlo_{devices}.json"
    env = dict(os.environ, XLA_FLAGS=f"--xla_force_host_platform_device_count={devices}", JAX_PLATFORMS="cpu")
    subprocess.run([sys.executable, str(SCRIPT), "--quick", "--json", str(out)], check=True, env=env,
                   capture_output=True, text=True)
    return json.loads(out.read_text())


def test_montecarlo_sharded_equals_one_device(tmp_path):
    one, four = run_montecarlo(tmp_path, 1), run_montecarlo(tmp_path, 4)
    assert (one["devices"], four["devices"]) == (1, 4)
    assert one["loads"] == four["loads"] >= 64
    assert four["padded_loads"] % 4 == 0 and four["padded_loads"] >= four["loads"]
    assert len(four["per_load_objective"]) == four["loads"]
    np.testing.assert_allclose(four["per_load_objective"], one["per_load_objective"], rtol=1e-12, atol=0)
    assert four["sprung_mass_kg"] == one["sprung_mass_kg"]


@pytest.mark.parametrize(("n", "devices", "expected"), [(1, 4, 4), (64, 4, 64), (66, 4, 68), (7, 1, 7)])
def test_padded_size(n, devices, expected):
    assert parallel.padded_size(n, devices) == expected


def test_padded_size_rejects_empty_batch():
    with pytest.raises(ValueError, match="batch size"):
        parallel.padded_size(0, 2)


def test_sharded_vmap_equals_vmap_and_unpads():
    x = jnp.linspace(0.0, 1.0, 5)
    f = parallel.sharded_vmap(lambda a: {"sin": jnp.sin(a), "sq": a**2})
    out = f(x)
    assert out["sin"].shape == (5,)
    np.testing.assert_array_equal(out["sin"], jax.vmap(jnp.sin)(x))
    np.testing.assert_array_equal(out["sq"], x**2)
