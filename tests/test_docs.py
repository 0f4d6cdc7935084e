"""The documentation: the site builds with `mkdocs build --strict`, its API reference covers every public name,
and the examples in the docstrings run (in float64, which `conftest.py` enables before they are collected)."""

from __future__ import annotations

import doctest
import importlib
import pkgutil
import re
import subprocess
import sys
import time
import types
from pathlib import Path

import pytest

import hpsjax

ROOT = Path(__file__).resolve().parents[1]
API_DIR = ROOT / "docs" / "reference" / "api"
# the command-line entry point: documented as a command (Getting started, Configuration), not as an API
NOT_API = {"cli"}


def _public_modules() -> list[str]:
    return sorted(
        m.name for m in pkgutil.iter_modules(hpsjax.__path__) if not m.name.startswith("_") and m.name not in NOT_API
    )


def _all_modules() -> list[types.ModuleType]:
    return [hpsjax] + [
        importlib.import_module(f"hpsjax.{m.name}")
        for m in pkgutil.iter_modules(hpsjax.__path__)
        if m.name != "__main__"
    ]


# ----- the site -----------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    for plugin in ("mkdocs", "material", "mkdocstrings", "mkdocstrings_handlers.python"):
        pytest.importorskip(plugin, reason=f"the docs extra is not installed ({plugin}): pip install -e '.[docs]'")
    out = tmp_path_factory.mktemp("site")
    start = time.perf_counter()
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "mkdocs",
            "build",
            "--strict",
            "--config-file",
            str(ROOT / "mkdocs.yml"),
            "--site-dir",
            str(out),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        env={**__import__("os").environ, "NO_MKDOCS_2_WARNING": "1"},
    )
    seconds = time.perf_counter() - start
    assert result.returncode == 0, f"mkdocs build --strict failed:\n{result.stdout}\n{result.stderr}"
    print(f"mkdocs build --strict: {seconds:.1f} s")
    return out


def _anchors(site: Path) -> set[str]:
    ids: set[str] = set()
    for page in (site / "reference" / "api").rglob("*.html"):
        ids |= set(re.findall(r'id="(hpsjax[\w.]*)"', page.read_text(encoding="utf-8")))
    return ids


def test_site_builds_strictly_with_every_page(site):
    # a broken link, a missing page, a page outside the nav or a docstring cross-reference to a name that does
    # not exist fails the strict build (the fixture); here: the pages a reader starts from are there
    for page in (
        "index.html",
        "getting-started/index.html",
        "reference/api/index.html",
        "reference/configuration/index.html",
        "validation/index.html",
        "DEVELOPING/index.html",
    ):
        assert (site / page).is_file(), page


def test_every_public_module_has_an_api_page():
    for name in _public_modules():
        module = importlib.import_module(f"hpsjax.{name}")
        assert hasattr(module, "__all__"), f"hpsjax.{name} defines no __all__ (its public names)"
        page = API_DIR / f"{name}.md"
        assert page.is_file() and f"::: hpsjax.{name}" in page.read_text(encoding="utf-8"), (
            f"add {page.relative_to(ROOT)} with the line '::: hpsjax.{name}' and put it in the nav of mkdocs.yml"
        )


def test_api_reference_renders_every_public_name(site):
    anchors = _anchors(site)
    missing = [
        f"hpsjax.{m}.{name}"
        for m in _public_modules()
        for name in importlib.import_module(f"hpsjax.{m}").__all__
        if f"hpsjax.{m}.{name}" not in anchors
    ]
    assert not missing, f"public names not in the API reference: {missing}"


def test_api_index_lists_the_top_level_names(site):
    index = (API_DIR / "index.md").read_text(encoding="utf-8")
    anchors = _anchors(site)
    for name in hpsjax.__all__:
        assert f"`hpsjax.{name}`" in index, f"docs/reference/api/index.md does not list hpsjax.{name}"
        obj = getattr(hpsjax, name)
        if isinstance(obj, types.ModuleType):
            assert obj.__name__ in anchors, f"{obj.__name__} has no API page"
        elif name != "__version__":
            assert f"{obj.__module__}.{name}" in anchors, f"hpsjax.{name}: {obj.__module__}.{name} is not rendered"


# ----- the examples in the docstrings -------------------------------------------------------------------------


def _doctests(module: types.ModuleType) -> list[doctest.DocTest]:
    """The module's examples, including those of the jit-wrapped functions in `__all__` (which `doctest`'s own
    search skips because they are not plain functions)."""
    finder = doctest.DocTestFinder(exclude_empty=True)
    found = {t.name: t for t in finder.find(module)}
    for name in getattr(module, "__all__", ()):
        obj = getattr(module, name)
        if (
            isinstance(obj, types.ModuleType)
            or not callable(obj)
            or obj.__doc__ is type(obj).__doc__
            or getattr(obj, "__module__", None) != module.__name__
        ):  # re-exports run in their own module
            continue
        for test in finder.find(obj, f"{module.__name__}.{name}", module=False, globs={}):
            found.setdefault(test.name, test)
    return sorted(found.values(), key=lambda t: t.name)


EXAMPLES = {m.__name__: _doctests(m) for m in _all_modules()}


def test_key_functions_have_examples():
    names = {t.name for tests in EXAMPLES.values() for t in tests if t.examples}
    for name in (
        "hpsjax.gas.GasModel",
        "hpsjax.gas.ideal_cv",
        "hpsjax.strut.charge",
        "hpsjax.metrics.rms",
        "hpsjax.metrics.wk_frequency_response",
        "hpsjax.manoeuvre.double_lane_change",
        "hpsjax.simulation.simulate",
    ):
        assert name in names, f"{name} lost its docstring example"


@pytest.mark.parametrize("module", sorted(m for m, tests in EXAMPLES.items() if any(t.examples for t in tests)))
def test_docstring_examples_run(module):
    import jax

    assert jax.config.jax_enable_x64, "the examples are written for float64 (tests/conftest.py enables it)"
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    report: list[str] = []
    for test in EXAMPLES[module]:
        runner.run(test, out=report.append)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, "".join(report)
    assert result.attempted > 0


# ----- the README, the front door -----------------------------------------------------------------------------


def test_readme_is_a_front_door():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(text.splitlines()) < 200
    quick = text.split("## Quick start", 1)[1].split("```bash\n", 1)[1].split("```", 1)[0]
    commands = quick.strip().splitlines()
    assert len(commands) == 2, "the Quick start is exactly two command lines"
    assert commands[1] in (ROOT / ".ci" / "run").read_text(encoding="utf-8"), ".ci/run must run the test line"
    # the README is not part of the site build, so its links are checked here
    for target in re.findall(r"\]\(((?:docs/)[^)#\s]+)", text):
        assert (ROOT / target).is_file(), f"README links to {target}, which does not exist"


def test_the_outputs_table_lists_every_output_of_a_simulation():
    import jax
    import jax.numpy as jnp

    page = (ROOT / "docs" / "models" / "integration.md").read_text(encoding="utf-8")
    documented = set(re.findall(r"^\| `(\w+)` \|", page.split("## The outputs of a simulation", 1)[1], flags=re.M))
    n = 4
    excitation = hpsjax.Excitation(
        road_height=jnp.zeros((2, 2 * n + 1)),
        road_rate=jnp.zeros((2, 2 * n + 1)),
        lateral_acceleration=jnp.zeros(2 * n + 1),
    )
    # traced, not compiled: only the names of the outputs are needed
    history = jax.eval_shape(
        lambda e: hpsjax.simulation.simulate(hpsjax.RollPlane(), hpsjax.Strut(), e, 1e-3).history, excitation
    )
    assert documented == set(history), (
        "docs/models/integration.md, 'The outputs of a simulation', is out of date: "
        f"missing {sorted(set(history) - documented)}, stale {sorted(documented - set(history))}"
    )


def test_getting_started_repeats_the_readme_quick_start():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    block = readme.split("## Quick start", 1)[1].split("```bash\n", 1)[1].split("```", 1)[0]
    assert block in (ROOT / "docs" / "getting-started.md").read_text(encoding="utf-8")


def test_the_readme_worked_example_is_the_script():
    """The README shows optimise/worked_example.py (which a slow test runs): its code block is the script's."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    block = readme.split("## Your own vehicle: a worked example", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    script = (ROOT / "optimise" / "worked_example.py").read_text(encoding="utf-8")
    assert len(block.splitlines()) > 20 and block in script, "README's worked example differs from the script"
