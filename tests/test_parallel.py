"""Sharding over devices gives the one-device answers: the load Monte Carlo on 4 host devices vs 1 device."""

import json
import os
import re
import socket
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hpsjax import metrics, parallel

SCRIPT = Path(__file__).resolve().parents[1] / "experiments" / "montecarlo_loads.py"


def run_montecarlo(tmp_path, devices, *extra):
    out = tmp_path / f"montecarlo_{devices}.json"
    env = dict(os.environ, XLA_FLAGS=f"--xla_force_host_platform_device_count={devices}", JAX_PLATFORMS="cpu")
    subprocess.run(
        [sys.executable, str(SCRIPT), "--quick", "--json", str(out), *extra],
        check=True,
        env=env,
        capture_output=True,
        text=True,
    )
    return json.loads(out.read_text())


def test_montecarlo_sharded_equals_one_device(tmp_path):
    """4 devices, each mapping its block of 17 at once, against 1 device mapping 66 loads in chunks of 16 (the
    last padded): the same per-load objectives."""
    one, four = run_montecarlo(tmp_path, 1, "--chunk", "16"), run_montecarlo(tmp_path, 4, "--chunk", "0")
    assert (one["devices"], four["devices"]) == (1, 4)
    assert (one["chunk"], four["chunk"]) == (16, 0)
    assert one["loads"] == four["loads"] >= 64
    assert four["padded_loads"] % 4 == 0 and four["padded_loads"] >= four["loads"]
    assert len(four["per_load_objective"]) == four["loads"]
    np.testing.assert_allclose(four["per_load_objective"], one["per_load_objective"], rtol=1e-12, atol=0)
    assert four["sprung_mass_kg"] == one["sprung_mass_kg"]


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_montecarlo_two_processes_equal_one_process(tmp_path):
    """`jax.distributed` on the CPU backend: two processes with one device each, a loopback coordinator; the
    per-load objectives equal a one-process run to 1e-12, and process 0 alone writes the JSON file."""
    common = [sys.executable, str(SCRIPT), "--loads", "5", "--steps", "300"]
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=1", JAX_PLATFORMS="cpu")
    single = tmp_path / "one.json"
    subprocess.run(common + ["--json", str(single)], check=True, env=env, capture_output=True, text=True)
    coordinator = f"127.0.0.1:{_free_port()}"
    outputs = [tmp_path / f"process{i}.json" for i in range(2)]
    workers = [
        subprocess.Popen(
            common
            + ["--json", str(outputs[i]), "--coordinator", coordinator, "--num-processes", "2", "--process-id", str(i)],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for i in range(2)
    ]
    for worker in workers:
        _, stderr = worker.communicate(timeout=600)
        assert worker.returncode == 0, stderr
    one, two = json.loads(single.read_text()), json.loads(outputs[0].read_text())
    assert not outputs[1].exists()
    assert (one["devices"], one["processes"]) == (1, 1)
    assert (two["devices"], two["processes"], two["padded_loads"]) == (2, 2, 6)
    assert two["sprung_mass_kg"] == one["sprung_mass_kg"] and len(two["per_load_objective"]) == 5
    np.testing.assert_allclose(two["per_load_objective"], one["per_load_objective"], rtol=1e-12, atol=0)


@pytest.mark.parametrize(("n", "devices", "expected"), [(1, 4, 4), (64, 4, 64), (66, 4, 68), (7, 1, 7)])
def test_padded_size(n, devices, expected):
    assert parallel.padded_size(n, devices) == expected


def test_padded_size_rejects_empty_batch():
    with pytest.raises(ValueError, match="batch size"):
        parallel.padded_size(0, 2)


def test_sharded_vmap_equals_vmap_and_unpads():
    """On 3 host devices (a child process: the device count is fixed when JAX starts) a batch of 5 is padded to 6,
    split over the devices and unpadded; the values equal plain `vmap`'s."""
    code = (
        "import jax, jax.numpy as jnp, numpy as np\n"
        "from hpsjax import parallel\n"
        "x = jnp.linspace(0.0, 1.0, 5)\n"
        "f = parallel.sharded_vmap(lambda a: {'sin': jnp.sin(a), 'sq': a**2})\n"
        "padded, n = parallel.pad_batch(x, jax.device_count())\n"
        "sharded = parallel.shard_batch(padded, parallel.batch_mesh())\n"
        "out = f(x)\n"
        "assert jax.device_count() == 3 and padded.shape == (6,) and n == 5\n"
        "assert len(sharded.sharding.device_set) == 3\n"
        "assert float(padded[5]) == float(x[4])\n"
        "assert out['sin'].shape == (5,) and out['sq'].shape == (5,)\n"
        "np.testing.assert_array_equal(out['sin'], jax.vmap(jnp.sin)(x))\n"
        "np.testing.assert_array_equal(out['sq'], x**2)\n"
        "print('ok')\n"
    )
    _child_prints_ok(code, "--xla_force_host_platform_device_count=3")


def test_batch_map_splits_the_wk_weighting_over_the_devices():
    """On 2 host devices `batch_map` equals plain `vmap` (values and gradients through the FFT of the Wk weighting
    and a scan), and its compiled program gathers nothing: under `jit(vmap)` on sharded inputs XLA's partitioner
    all-gathers the batch before each FFT (every device weights every load), which `shard_map` avoids."""
    code = (
        "import jax, jax.numpy as jnp, numpy as np\n"
        "jax.config.update('jax_enable_x64', True)\n"
        "from hpsjax import metrics, parallel\n"
        "t = jnp.arange(600) * 1e-3\n"
        "def f(c, m):\n"
        "    y = jax.lax.scan(lambda s, ti: (s + 1e-3 * (jnp.sin(20 * ti) - c * s) / m, s), 0.0, t)[1]\n"
        "    return metrics.wk_weighted_rms(y, 1e-3)\n"
        "m = parallel.shard_batch(jnp.linspace(1.0, 2.0, 8), parallel.batch_mesh())\n"
        "mapped = jax.jit(parallel.batch_map(f, in_axes=(None, 0)))\n"
        "plain = jax.jit(jax.vmap(f, in_axes=(None, 0)))\n"
        "np.testing.assert_allclose(mapped(3.0, m), plain(3.0, m), rtol=1e-13, atol=0)\n"
        "g = jax.grad(lambda c: jnp.mean(parallel.batch_map(f, in_axes=(None, 0))(c, m)))(3.0)\n"
        "h = jax.grad(lambda c: jnp.mean(jax.vmap(f, in_axes=(None, 0))(c, m)))(3.0)\n"
        "np.testing.assert_allclose(g, h, rtol=1e-12)\n"
        "assert 'all-gather' not in mapped.lower(3.0, m).compile().as_text()\n"
        "assert 'all-gather' in plain.lower(3.0, m).compile().as_text()  # what batch_map avoids\n"
        "try:\n"
        "    parallel.batch_map(f, in_axes=(None, 0))(3.0, jnp.ones(3))\n"
        "except ValueError as e:\n"
        "    assert 'not a multiple' in str(e)\n"
        "else:\n"
        "    raise AssertionError('an odd batch was accepted')\n"
        "print('ok')\n"
    )
    _child_prints_ok(code, "--xla_force_host_platform_device_count=2")


def _scan_wk(c, m):
    """A scan and the Wk weighting's FFT of one element: the simulator's shape in small."""
    t = jnp.arange(300) * 1e-3
    y = jax.lax.scan(lambda s, ti: (s + 1e-3 * (jnp.sin(20 * ti) - c * s) / m, s), 0.0, t)[1]
    return {"wk": metrics.wk_weighted_rms(y, 1e-3), "last": y[-1]}


@pytest.mark.parametrize("n, chunk", [(12, 4), (11, 4), (3, 4), (1, 1)])
def test_vmap_in_chunks_equals_vmap(n, chunk):
    """Whole chunks, a padded last chunk (11 = 4 + 4 + 3), a batch smaller than one chunk: the values and the
    gradient through the loop over chunks (padding included) are vmap's to rounding."""
    m = jnp.linspace(1.0, 2.0, n)
    chunked = jax.jit(parallel.vmap_in_chunks(_scan_wk, in_axes=(None, 0), chunk=chunk))
    plain = jax.jit(jax.vmap(_scan_wk, in_axes=(None, 0)))
    got, want = chunked(3.0, m), plain(3.0, m)
    for key in want:
        assert got[key].shape == (n,)
        np.testing.assert_allclose(np.asarray(got[key]), np.asarray(want[key]), rtol=1e-14, atol=0)

    def mean_wk(mapper):
        return lambda c, masses: jnp.mean(mapper(_scan_wk, in_axes=(None, 0))(c, masses)["wk"])

    grad_chunked = jax.grad(mean_wk(lambda f, in_axes: parallel.vmap_in_chunks(f, in_axes, chunk)), argnums=(0, 1))
    grad_plain = jax.grad(mean_wk(lambda f, in_axes: jax.vmap(f, in_axes=in_axes)), argnums=(0, 1))
    for a, b in zip(grad_chunked(3.0, m), grad_plain(3.0, m)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-13, atol=0)


def test_vmap_in_chunks_loops_over_chunks():
    """The chunked program is a loop whose body maps one chunk (not the whole batch at once)."""
    m = jnp.linspace(1.0, 2.0, 16)
    text = jax.jit(parallel.vmap_in_chunks(_scan_wk, in_axes=(None, 0), chunk=4)).lower(3.0, m).as_text()
    plain = jax.jit(jax.vmap(_scan_wk, in_axes=(None, 0))).lower(3.0, m).as_text()
    # the Wk weighting's spectra (300 samples, zero-padded to 640: 321 bins), batched over 16 or over one chunk
    spectra = {int(b) for b in re.findall(r"tensor<(\d+)x321xcomplex<f64>>", text)}
    assert 4 in spectra and 16 not in spectra
    assert 16 in {int(b) for b in re.findall(r"tensor<(\d+)x321xcomplex<f64>>", plain)}


@pytest.mark.parametrize("chunk", [0, -3, 2.5, True, "8"])
def test_vmap_in_chunks_rejects_bad_chunk(chunk):
    with pytest.raises(ValueError, match=r"chunk = .* \(elements\) is outside the allowed range"):
        parallel.vmap_in_chunks(_scan_wk, chunk=chunk)
    with pytest.raises(ValueError, match=r"chunk = "):
        parallel.sharded_vmap(jnp.sin, chunk=chunk)


def test_vmap_in_chunks_takes_pytrees_and_refuses_unequal_batches():
    f = parallel.vmap_in_chunks(lambda d, c: {"s": d["a"] * c + d["b"]}, in_axes=(0, None), chunk=2)
    d = {"a": jnp.arange(5.0), "b": jnp.ones(5)}
    np.testing.assert_array_equal(np.asarray(f(d, 3.0)["s"]), np.arange(5.0) * 3.0 + 1.0)
    with pytest.raises(ValueError, match=r"leading sizes = \[4, 5\] \(elements\) differ"):
        f({"a": jnp.arange(5.0), "b": jnp.ones(4)}, 3.0)


def test_batch_map_in_chunks_on_two_devices():
    """`batch_map(chunk=...)` on 2 host devices: each device loops over its block in chunks (block 6, chunk 4: one
    padded chunk); values and gradients equal plain vmap's to rounding."""
    code = (
        "import jax, jax.numpy as jnp, numpy as np\n"
        "jax.config.update('jax_enable_x64', True)\n"
        "from hpsjax import metrics, parallel\n"
        "t = jnp.arange(300) * 1e-3\n"
        "def f(c, m):\n"
        "    y = jax.lax.scan(lambda s, ti: (s + 1e-3 * (jnp.sin(20 * ti) - c * s) / m, s), 0.0, t)[1]\n"
        "    return metrics.wk_weighted_rms(y, 1e-3)\n"
        "m = parallel.shard_batch(jnp.linspace(1.0, 2.0, 12), parallel.batch_mesh())\n"
        "mapped = jax.jit(parallel.batch_map(f, in_axes=(None, 0), chunk=4))\n"
        "plain = jax.jit(jax.vmap(f, in_axes=(None, 0)))\n"
        "np.testing.assert_allclose(mapped(3.0, m), plain(3.0, m), rtol=1e-14, atol=0)\n"
        "g = jax.grad(lambda c: jnp.mean(parallel.batch_map(f, in_axes=(None, 0), chunk=4)(c, m)))(3.0)\n"
        "h = jax.grad(lambda c: jnp.mean(jax.vmap(f, in_axes=(None, 0))(c, m)))(3.0)\n"
        "np.testing.assert_allclose(g, h, rtol=1e-13)\n"
        "assert 'all-gather' not in mapped.lower(3.0, m).compile().as_text()\n"
        "print('ok')\n"
    )
    _child_prints_ok(code, "--xla_force_host_platform_device_count=2")


def _child_prints_ok(code: str, xla_flags: str | None) -> None:
    out = _configure_in_child(code, xla_flags)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


def _configure_in_child(code: str, xla_flags: str | None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    if xla_flags is not None:
        env["XLA_FLAGS"] = xla_flags
    return subprocess.run(
        [sys.executable, "-c", code], env=dict(env, JAX_PLATFORMS="cpu"), capture_output=True, text=True, check=False
    )


def test_configure_cpu_sets_devices_and_vector_width_before_jax_starts():
    code = "from hpsjax.parallel import configure_cpu\nprint(configure_cpu(3))\nimport jax\nprint(jax.device_count())\n"
    out = _configure_in_child(code, None)
    assert out.returncode == 0, out.stderr
    flags, count = out.stdout.split("\n")[:2]
    assert "--xla_force_host_platform_device_count=3" in flags and "--xla_cpu_prefer_vector_width" not in flags
    assert count == "3"


def test_configure_cpu_defaults_compile_arctan_correctly():
    """Under `configure_cpu()`'s flags a vmapped `jnp.arctan` equals NumPy's (with 512-bit vectors jax 0.10.2's
    XLA:CPU gets it wrong by up to 13x at a batch of 64 on AVX-512 CPUs, which broke the full vehicle's tyres)."""
    code = (
        "from hpsjax.parallel import configure_cpu\n"
        "configure_cpu(1)\n"
        "import jax, jax.numpy as jnp, numpy as np\n"
        "jax.config.update('jax_enable_x64', True)\n"
        "x = np.linspace(-3.0, 3.0, 64)\n"
        "np.testing.assert_allclose(jax.jit(jax.vmap(jnp.arctan))(jnp.asarray(x)), np.arctan(x), rtol=1e-14)\n"
        "print('ok')\n"
    )
    _child_prints_ok(code, None)


def test_configure_cpu_keeps_the_users_flags():
    code = "from hpsjax.parallel import configure_cpu\nprint(configure_cpu(3, vector_width=None))\n"
    out = _configure_in_child(code, "--xla_force_host_platform_device_count=1")
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "--xla_force_host_platform_device_count=1"


def test_configure_cpu_refuses_after_jax_started():
    code = (
        "import jax.numpy as jnp\njnp.zeros(1).block_until_ready()\n"
        "from hpsjax.parallel import configure_cpu\nconfigure_cpu(2)\n"
    )
    out = _configure_in_child(code, None)
    assert out.returncode != 0 and "must run before JAX starts" in out.stderr


@pytest.mark.parametrize(
    ("kwargs", "message"), [({"devices": 0}, "devices = 0"), ({"vector_width": 384}, "vector_width = 384")]
)
def test_configure_cpu_rejects_bad_values(kwargs, message):
    with pytest.raises(ValueError, match=message):
        parallel.configure_cpu(**kwargs)


def test_montecarlo_refuses_a_negative_chunk_before_any_simulation(tmp_path, capsys):
    """`--chunk -1`: exit 2, one line naming the option, its value, unit and range; no file written."""
    sys.path.insert(0, str(SCRIPT.parent))
    import _common
    import montecarlo_loads

    out = tmp_path / "mc.json"
    assert _common.run(montecarlo_loads.main, ["--chunk", "-1", "--json", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--chunk = -1 (loads) is outside the allowed range [0, inf)" in err[0]
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_montecarlo_default_chunk_is_the_benchmarks_on_a_cpu(tmp_path):
    """Without --chunk the script maps each CPU device's block in the benchmark's chunks (0, the whole block, is
    the GPU default); the JSON records the chunk used."""
    sys.path.insert(0, str(SCRIPT.parent))
    import benchmark
    import montecarlo_loads

    out = tmp_path / "mc.json"
    assert montecarlo_loads.main(["--loads", "3", "--steps", "20", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["chunk"] == benchmark.CHUNK


def test_chunk_sizes_script_compares_chunks_and_refuses_bad_lists(tmp_path, capsys):
    """experiments/chunk_sizes.py at toy size: one row per chunk size, the chunked objectives equal the whole
    block's to rounding, XLA's temporaries reported; a bad `--chunks` list exits 2 in one line, writing nothing."""
    sys.path.insert(0, str(SCRIPT.parent))
    import _common
    import chunk_sizes

    out = tmp_path / "chunks.json"
    args = ["--batch", "6", "--steps", "30", "--chunks", "0,4", "--repeats", "1", "--no-gradient", "--json", str(out)]
    assert chunk_sizes.main(args) == 0
    result = json.loads(out.read_text())
    assert [row["chunk"] for row in result["rows"]] == [0, 4] and result["reference_chunk"] == 0
    for row in result["rows"]:
        assert row["forward_s"] > 0 and row["forward_temp_bytes"] >= 0 and "gradient_s" not in row
        assert row["max_relative_difference"] <= 1e-14
    capsys.readouterr()
    bad = tmp_path / "bad.json"
    for chunks in ("-1", "4,x", ""):
        with pytest.raises(SystemExit) as exit_info:  # argparse's own exit, before any compilation
            chunk_sizes.main(["--chunks", chunks, "--json", str(bad)])
        assert exit_info.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--chunks" in err[0] and "integer" in err[0]
    assert _common.run(chunk_sizes.main, ["--repeats", "0", "--json", str(bad)]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert not bad.exists()
