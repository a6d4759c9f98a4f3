"""`quadsitl sweep` as a user runs it: a real Dask scheduler and workers on 127.0.0.1 (on TLS), the local
cluster, a worker killed mid-sweep, a sweep interrupted and resumed, and the specs it refuses."""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest

from quadsitl.sweeps import spec
from quadsitl.sweeps.results import TIMING
from tests import ROOT
from tests.processes import free_tcp_port, popen, run, running, start

# 16 firmware flights of 60 s (about half a second each): long enough to kill a worker among them
SPEC = """
[run]
engine = "firmware"
sensors = "real"
duration = 60
window = 20

[grid]
adapt = ["alt", "emod"]
D1 = [0.5, 1.5]

[random]
samples = 4
draw_seed = 7
seed = { integers = [0, 1000] }
payload = { uniform = [0.0, 0.05] }
"""
N_FLIGHTS = 16
NOT_THE_FLIGHT = {*TIMING, "flight_s", "session"}  # the machine's speed and the invocation, not the flight


def _sweep(*args: str) -> subprocess.Popen[str]:
    # SIGINT as a terminal's Ctrl-C finds it, even when the suite runs in the background (where the
    # shell starts it, and so every child, with SIGINT ignored)
    return popen([sys.executable, "-m", "quadsitl.cli", "sweep", *args], cwd=ROOT, text=True,
                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=dict(os.environ, PYTHONUNBUFFERED="1"),
                 preexec=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _rows(out: Path) -> dict[str, dict[str, Any]]:
    return {r["run_id"]: r for r in pq.read_table(out / "results.parquet").to_pylist()}


def _flight(row: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in row.items() if k not in NOT_THE_FLIGHT}


def _wait_rows(out: Path, n: int, p: subprocess.Popen[str], timeout: float) -> None:
    """Until the table on disk has n rows (it is written every couple of seconds)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        assert p.poll() is None, p.communicate()
        if (out / "results.parquet").exists() and len(_rows(out)) >= n:
            return
        time.sleep(0.2)
    raise AssertionError(f"fewer than {n} rows after {timeout} s")


@pytest.fixture(scope="module")
def local(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, dict[str, Any]]]:
    """The spec on the local cluster (two workers): the reference rows."""
    d = tmp_path_factory.mktemp("local")
    (d / "spec.toml").write_text(SPEC)
    p = _sweep(str(d / "spec.toml"), "--out", str(d / "out"), "--workers", "2", "--no-progress")
    stdout, stderr = p.communicate(timeout=300)
    assert p.returncode == 0, stderr
    assert f"{N_FLIGHTS} flights in" in stdout and "on 2 workers" in stdout
    return d, _rows(d / "out")


@pytest.mark.system
def test_a_sweep_flies_every_combination_and_draw_once(local: tuple[Path, dict[str, dict[str, Any]]]) -> None:
    d, rows = local
    assert len(rows) == N_FLIGHTS and all(r["error"] == "" for r in rows.values())
    assert {(r["adapt"], r["D1"]) for r in rows.values()} == {("alt", 0.5), ("alt", 1.5), ("emod", 0.5),
                                                              ("emod", 1.5)}
    assert all(r["engine"] == "firmware" and r["duration"] == 60.0 and r["sensors"] == "real"
               for r in rows.values())
    seeds = {r["seed"] for r in rows.values()}
    assert len(seeds) > 8 and all(0 <= s <= 1000 for s in seeds)  # drawn: the sensor noise spreads
    assert all(0.0 <= r["payload"] <= 0.05 and r["ram_bytes"] > 0 and r["cpu_load_max"] > 0
               and math.isfinite(r["rms_z_m"]) for r in rows.values())
    # the figures are the run's own: the same flight through `quadsitl run` gives the same RMS
    one = next(iter(rows.values()))
    flight = next(f for f in spec.load(d / "spec.toml").flights()
                  if spec.run_id(spec.config(f)) == one["run_id"])
    from quadsitl.engines import run

    summary, _ = run(spec.config(flight))
    assert summary["rms_m"]["x"] == one["rms_x_m"] and summary["max_abs_w"][3] == one["max_w4"]
    csv = (d / "out" / "results.csv").read_text().splitlines()
    assert len(csv) == 1 + N_FLIGHTS and csv[0].startswith('"run_id"')
    md = (d / "out" / "summary.md").read_text()
    assert "| adapt | D1 | n |" in md and "| alt | 0.5 | 4 |" in md
    for fig in ("by_adapt.png", "by_D1.png", "heat_adapt_D1.png"):
        assert (d / "out" / fig).stat().st_size > 1000 and f"]({fig})" in md


def recipe_certificates(tmp: Path) -> list[str]:
    """docs/sweeps.md's openssl commands, as written there, run in `tmp`: the --tls-* options of the
    files they make."""
    text = (ROOT / "docs" / "sweeps.md").read_text()
    commands = [c.replace("\\\n", " ") for c in re.findall(r"^openssl (?:[^\n]*\\\n)*[^\n]*", text, re.M)]
    assert len(commands) == 2, commands
    for c in commands:
        r = run(["sh", "-c", c], timeout=30, capture_output=True, text=True, cwd=tmp)
        assert r.returncode == 0, (c, r.stderr)
    return ["--tls-ca-file", str(tmp / "ca.pem"), "--tls-cert", str(tmp / "node.pem"), "--tls-key",
            str(tmp / "node.key")]


@pytest.mark.system
def test_a_cluster_that_loses_a_worker_mid_sweep_still_gives_every_row(
        tmp_path: Path, local: tuple[Path, dict[str, dict[str, Any]]]) -> None:
    """`dask scheduler` and two `dask worker`s on 127.0.0.1, on TLS with docs/sweeps.md's certificates;
    one is SIGKILLed once flights have finished: Dask flies its flights again on the other, and every row
    equals the local cluster's."""
    d, want = local
    tls = recipe_certificates(tmp_path)
    port = free_tcp_port()
    addr = f"tls://127.0.0.1:{port}"
    with running(tmp_path) as procs:
        sched = start(procs, tmp_path, "scheduler", "dask", "scheduler", "--host", "127.0.0.1", "--port",
                      str(port), "--no-dashboard", "--dashboard-address", f"127.0.0.1:{free_tcp_port()}",
                      *tls)
        assert sched.wait_for("Scheduler at", 60), sched.text()
        workers = [start(procs, tmp_path, f"worker{i}", "dask", "worker", addr, "--nthreads", "1",
                         "--no-nanny", "--host", "127.0.0.1", "--no-dashboard", *tls) for i in range(2)]
        for w in workers:
            assert w.wait_for("Registered to", 60), w.text()
        out = tmp_path / "out"
        p = _sweep(str(d / "spec.toml"), "--out", str(out), "--scheduler", addr, "--no-progress", *tls)
        try:
            _wait_rows(out, 3, p, 120)
            workers[0].p.send_signal(signal.SIGKILL)
            assert p.poll() is None and len(_rows(out)) < N_FLIGHTS  # mid-sweep
            stdout, stderr = p.communicate(timeout=300)
        finally:
            if p.poll() is None:
                p.kill()
        assert workers[0].p.wait(10) == -signal.SIGKILL
        assert p.returncode == 0, stderr
        assert "on 2 workers" in stdout and "warning" not in stderr
    got = _rows(out)
    assert len(got) == N_FLIGHTS
    assert {k: _flight(r) for k, r in got.items()} == {k: _flight(r) for k, r in want.items()}


def _interrupted(spec: Path, out: Path, sig: int) -> dict[str, dict[str, Any]]:
    """The sweep stopped by `sig` once three flights are in its table: exit 130, what finished kept."""
    p = _sweep(str(spec), "--out", str(out), "--workers", "1", "--no-progress")
    _wait_rows(out, 3, p, 120)
    p.send_signal(sig)
    stdout, stderr = p.communicate(timeout=120)
    assert p.returncode == 130, stderr
    assert "interrupted" in stdout and "Traceback" not in stderr
    first = _rows(out)
    assert 3 <= len(first) < N_FLIGHTS and {r["session"] for r in first.values()} == {1}
    return first


@pytest.mark.system
def test_an_interrupted_sweep_resumes_without_flying_a_finished_flight_again(
        tmp_path: Path, local: tuple[Path, dict[str, dict[str, Any]]]) -> None:
    """Ctrl-C: what has finished is written, and the same command again flies only the rest."""
    d, want = local
    out = tmp_path / "out"
    first = _interrupted(d / "spec.toml", out, signal.SIGINT)
    p = _sweep(str(d / "spec.toml"), "--out", str(out), "--workers", "2", "--no-progress")
    stdout, stderr = p.communicate(timeout=300)
    assert p.returncode == 0, stderr
    assert f"{N_FLIGHTS} flights, {len(first)} in" in stdout and f"{N_FLIGHTS - len(first)} to fly" in stdout
    got = _rows(out)
    assert len(got) == N_FLIGHTS
    for k, r in first.items():  # the finished flights kept their rows: not flown again
        assert got[k] == r
    assert sum(r["session"] == 2 for r in got.values()) == N_FLIGHTS - len(first)
    assert {k: _flight(r) for k, r in got.items()} == {k: _flight(r) for k, r in want.items()}


@pytest.mark.system
def test_a_batch_system_s_sigterm_stops_a_sweep_as_ctrl_c_does(
        tmp_path: Path, local: tuple[Path, dict[str, dict[str, Any]]]) -> None:
    d, want = local
    for k, r in _interrupted(d / "spec.toml", tmp_path / "out", signal.SIGTERM).items():
        assert _flight(r) == _flight(want[k])


@pytest.mark.parametrize(
    "text, needle",
    [
        ("[run]\ndurration = 5\n", "[run] durration: unknown option of quadsitl run"),
        ("[run]\nduration = 'long'\n", "[run] duration = 'long': argument --duration: not a number"),
        ("[run]\nduration = true\n", "[run] duration: takes a number or a word, not true/false"),
        ("[run]\nseed = 1.5\n", "[run] seed = 1.5: argument --seed: invalid int value"),
        ("[grid]\nD1 = []\n", "[grid] D1: needs a non-empty list of values"),
        ("[grid]\nengine = ['ideal', 'warp']\n", "[grid] engine = 'warp': argument --engine: invalid choice"),
        ("[grid]\nD1 = 1.0\n", "[grid] D1: needs a non-empty list of values, got 1.0"),
        ("[random]\nsamples = 3\npayload = { beta = [1, 2] }\n", "[random] payload: a distribution is one"),
        ("[random]\nsamples = 3\npayload = { uniform = [0.1, 0.0] }\n", "uniform needs lo < hi"),
        ("[random]\nsamples = 3\npayload = { normal = [0.0, -1] }\n", "normal needs a standard deviation"),
        ("[random]\nsamples = 3\nseed = { integers = [0.5, 3] }\n", "integers needs two whole numbers"),
        ("[random]\nsamples = 0\nseed = { integers = [0, 3] }\n", "samples: needs a whole number of at"),
        ("[random]\nseed = { integers = [0, 3] }\n", "samples: how many draws"),
        ("[random]\nsamples = 3\nengine = { choice = ['ideal', 'warp'] }\n", "invalid choice: 'warp'"),
        ("[run]\n'set.K1' = -0.1\n", "[run] set.K1 = -0.1: K1 must be a positive finite number"),
        ("[grid]\n'set.K9' = [1]\n", "[grid] set.K9: unknown controller parameter 'K9'"),
        ("[run]\nD1 = 1.0\n[grid]\nD1 = [0.5]\n", "[grid] D1: also in [run]"),
        ("[runs]\nD1 = 1.0\n", "[runs]: unknown table"),
        ("[run]\nout = 'x'\n", "[run] out: unknown option"),
        ("[run\n", "not TOML"),
        ("[run]\nset.K1 = 0.2\n", 'a controller parameter\'s key is quoted, "set.FIELD"'),
        ("[run]\npayload-t = 1\npayload_t = 5\n", "given twice (dashes and underscores"),
        ("[random]\nsamples = 2\ndraw_seed = -1\nseed = { integers = [0, 3] }\n", "draw_seed: needs a whole"),
    ],
)
def test_a_bad_spec_is_refused_before_anything_flies(text: str, needle: str, tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    """The command's own entry point, in this process (a spec is refused before any cluster starts)."""
    from quadsitl.cli import main

    (tmp_path / "spec.toml").write_text(text)
    assert main(["sweep", str(tmp_path / "spec.toml"), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("quadsitl sweep: error: ") and needle in err
    assert not (tmp_path / "out").exists()


@pytest.mark.system
def test_a_combination_that_cannot_fly_is_a_row_and_traces_and_the_progress_bar(tmp_path: Path) -> None:
    """Every value is good alone; a CMAC table of 4096 slots does not fit the chip's RAM: that flight's
    row says so, and the sweep goes on. --traces writes each flown flight's trace as `quadsitl run` writes
    it; the progress bar says the count, the flights a minute and the time left."""
    (tmp_path / "spec.toml").write_text('[run]\nengine = "firmware"\nduration = 2\nwindow = 1\n'
                                        '[grid]\nhash_size = [256, 4096]\nadapt = ["alt", "emod"]\n')
    p = _sweep(str(tmp_path / "spec.toml"), "--out", str(tmp_path / "out"), "--workers", "1", "--traces")
    stdout, stderr = p.communicate(timeout=300)
    assert p.returncode == 0, stderr
    assert "4/4 flights" in stderr and "/min" in stderr and "left" in stderr
    assert "2 flights could not fly" in stdout
    rows = _rows(tmp_path / "out")
    for rid, row in rows.items():
        trace = tmp_path / "out" / "traces" / f"{rid}.csv"
        if row["hash_size"] == 4096:
            assert "bytes of RAM and the MC9S12XDP512 has 32768" in row["error"]
            assert row["rms_x_m"] is None and not trace.exists()
            continue
        assert row["error"] == "" and math.isfinite(row["rms_x_m"]) and row["ram_bytes"] > 0
        lines = trace.read_text().splitlines()
        assert lines[0].startswith("t,x,y,z") and lines[0].endswith("adc9") and len(lines) == 1 + 2 * 50


@pytest.mark.system
def test_small_negative_values_and_draws_out_of_range_are_flights_not_refusals(tmp_path: Path) -> None:
    """A value such as -1e-05 is a number on the command line, not an option; a draw out of its option's
    range (a negative duration from a normal) is that flight's row with the reason, and the rest fly."""
    doc = {"run": {"payload": -1e-5, "window": 0.5}, "random": {"samples": 6, "draw_seed": 4,
                                                                "duration": {"normal": [1.0, 1.0]},
                                                                "heading": {"normal": [0.0, 1e-5]}}}
    sp = spec.parse(doc)
    flights = sp.flights()
    assert any(f.values["duration"] <= 0 for f in flights) and any(f.values["duration"] > 0 for f in flights)
    toml = ('[run]\npayload = -1e-5\nwindow = 0.5\n[random]\nsamples = 6\ndraw_seed = 4\n'
            'duration = { normal = [1.0, 1.0] }\nheading = { normal = [0.0, 1e-5] }\n')
    (tmp_path / "spec.toml").write_text(toml)
    from quadsitl.sweeps.sweep import sweep

    st = sweep(tmp_path / "spec.toml", tmp_path / "out", workers=1, progress=False)
    rows = _rows(tmp_path / "out")
    assert len(rows) == 6 and st.flown == sum(f.values["duration"] > 0 for f in flights)
    for r in rows.values():
        if r["duration"] <= 0:
            assert "--duration: must be positive" in r["error"] and r["rms_x_m"] is None
        else:
            assert r["error"] == "" and r["payload"] == -1e-5 and abs(r["heading"]) < 1e-3


def _die(_: int) -> int:
    os._exit(3)  # a flight that takes its worker down with it


@pytest.mark.system
def test_a_flight_whose_worker_dies_is_the_map_s_failure_not_the_end() -> None:
    """Dask gives up on a task that kills its workers (KilledWorker); the executor hands that to the
    caller's `failed` (the sweep makes it the flight's row) and goes on with the others."""
    import dask

    from quadsitl.sweeps.executor import Executor

    with dask.config.set({"distributed.scheduler.allowed-failures": 0}), Executor(workers=1) as ex:
        got = dict(ex.map(_die, [1], failed=lambda i, e: -1 if type(e).__name__ == "KilledWorker" else -2))
        assert got == {1: -1}
        assert dict(ex.map(abs, [-5, 6])) == {-5: 5, 6: 6}  # the cluster flies on
