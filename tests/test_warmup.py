"""tfopt.warmup: after it, solving the shipped examples compiles no kernel.

A numba dispatcher with ``cache=True`` looks each new signature up in its disk cache first;
``dispatcher.stats.cache_misses`` counts, per signature, the lookups that found nothing, i.e.
the compilations (numba docs, "Cache sharing" / ``Dispatcher.stats``). A solve that needs a
kernel the warm-up did not compile would add a miss.
"""

import subprocess
import sys
from pathlib import Path

import pytest

import tfopt
from tfopt.warmup import PARTS, default_processes, run_part, warmup

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _misses() -> dict[str, int]:
    """Cache misses of every compiled function of every loaded tfopt module."""
    out = {}
    for name, mod in list(sys.modules.items()):
        if not name.startswith("tfopt"):
            continue
        for f in list(vars(mod).values()):
            if hasattr(f, "stats") and hasattr(f, "py_func"):
                key = f"{f.py_func.__module__}.{f.py_func.__qualname__}"
                out[key] = sum(f.stats.cache_misses.values())
    return out


@pytest.fixture(scope="module")
def warmed():
    return warmup()


def test_warmup_times_its_parts(warmed):
    expected = {*PARTS, "bytecode", "total"} | ({"load"} if default_processes() > 1 else set())
    assert set(warmed) == expected
    assert all(v >= 0.0 for v in warmed.values())
    assert warmed["total"] >= max(warmed[p] for p in PARTS)


@pytest.mark.parametrize("example", ["hill.toml", "moving_target_tangent.toml",
                                     "jacksboro_popup.toml", "hill_wind_clockwise.toml"])
def test_examples_compile_nothing_after_warmup(warmed, example):
    sc = tfopt.load_scenario(EXAMPLES / example)
    before = _misses()
    tfopt.solve(sc)
    after = _misses()
    grown = {k: v - before.get(k, 0) for k, v in after.items() if v > before.get(k, 0)}
    assert not grown, f"{example} compiled after the warm-up: {grown}"


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="processes=0"):
        warmup(processes=0)
    with pytest.raises(ValueError, match="unknown warm-up part 'maps'"):
        run_part("maps")


def test_warmup_writes_every_modules_bytecode(warmed):
    import importlib.util

    package = Path(tfopt.__file__).parent
    sources = sorted(package.rglob("*.py"))
    assert len(sources) > 20
    stale = [str(p.relative_to(package)) for p in sources
             if not Path(importlib.util.cache_from_source(p)).is_file()
             or Path(importlib.util.cache_from_source(p)).stat().st_mtime < p.stat().st_mtime]
    assert not stale, f"no bytecode after the warm-up: {stale}"


def test_warmup_from_a_script_without_a_main_guard(tmp_path):
    # multiprocessing's spawned workers re-import the caller's main script (Python docs,
    # multiprocessing, "Safe importing of main module"); the warm-up's workers must not
    script = tmp_path / "install.py"
    script.write_text("from tfopt.warmup import warmup\nprint(sorted(warmup(2)))\n")
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.count("[") == 1 and "'load'" in out.stdout


def test_a_failed_worker_only_moves_its_parts_here(monkeypatch):
    import tfopt.warmup as wu

    monkeypatch.setattr(wu, "_WORKER", "import sys; sys.exit(3)")
    times = wu.warmup(2)
    assert set(PARTS) <= set(times) and "load" in times
