"""Faults around `jaxwing design` in real processes (issue 31): a design killed
part-way leaves no partial output and the next runs succeed; two designs at once on
one cache directory (`JAXWING_CACHE_DIR`) give the same results. The small wing of
`tests/test_analysis.py` on 6 elements, its pull-up only, no mesh check or stability.
"""

import json
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from test_analysis import WING_TOML

ROOT = Path(__file__).resolve().parents[1]


def _design(tmp, name, cache):
    """A `jaxwing design` process writing tmp/<name>.json and tmp/<name>_plots."""
    env = dict(os.environ, JAXWING_CACHE_DIR=str(cache),
               PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    argv = [sys.executable, "-u", "-m", "jaxwing.cli", "design", str(tmp / "wing.toml"), "--n-span", "6",
            "--no-mesh-check", "--no-stability", "--workers", "1",
            "--json", str(tmp / f"{name}.json"), "--plots", str(tmp / f"{name}_plots")]
    return subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _results(path):
    """The JSON without its timings, the plots by file name."""
    r = json.loads(path.read_text())
    r.pop("timings_s")
    r["plots"] = [Path(p).name for p in r["plots"]]
    for c in r["cases"].values():
        c.pop("seconds")
    return r


def test_a_killed_design_leaves_nothing_and_two_designs_share_one_cache(tmp_path):
    (tmp_path / "wing.toml").write_text(WING_TOML)
    cache = tmp_path / "cache"
    killed = _design(tmp_path, "killed", cache)
    watchdog = threading.Timer(300, killed.kill)
    watchdog.start()
    try:
        # the progress table's header comes right before the sizing starts
        started = any(line.startswith("  case ") for line in killed.stdout)
    finally:
        killed.send_signal(signal.SIGKILL)
        killed.wait()
        watchdog.cancel()
    assert started, killed.stderr.read()
    assert killed.returncode == -signal.SIGKILL
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cache", "wing.toml"]  # no JSON, plots or temporary file

    runs = [_design(tmp_path, name, cache) for name in ("a", "b")]
    for p in runs:
        try:
            p.communicate(timeout=400)
        except subprocess.TimeoutExpired:
            p.kill()
            pytest.fail("a design did not finish")
    assert [p.returncode for p in runs] == [0, 0], [p.stderr.read() if p.stderr else "" for p in runs]
    a, b = _results(tmp_path / "a.json"), _results(tmp_path / "b.json")
    assert a == b and a["masses"]["wingbox_kg"] > 0 and a["cases"]["pullup"]["converged"]
    assert len(a["plots"]) == 5 and a["plots_reason"] is None
    assert not list(tmp_path.rglob(".jaxwing-*.json"))
