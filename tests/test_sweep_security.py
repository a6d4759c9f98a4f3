"""What a sweep lets others do: its local Dask cluster runs only the code of who holds its certificate and
serves no HTTP; a scheduler's certificates are checked before connecting, and a plain tcp:// one is
warned of (tests/test_sweep.py flies a sweep on a tls:// one); a spec cannot grow the sweep's memory or
stack without bound; `--out` is said where it leads."""

from __future__ import annotations

import http.client
import json
import math
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from quadsitl.cli import main
from quadsitl.sweeps import spec
from quadsitl.sweeps.executor import Executor
from tests import ROOT
from tests.processes import free_tcp_port, run

# Tries each target with each way in; prints a JSON line an attempt: {"target", "how", "ran", "error"}.
# "scheduler": a Dask Client, then `run` on every worker; a worker or a nanny: its own `run` handler.
# Without the cluster's certificate: plain TCP, and TLS with a certificate of its own making.
ATTACK = r"""
import asyncio, json, os, sys
from distributed import Client
from distributed.core import rpc
from distributed.protocol.pickle import dumps
from distributed.security import Security

arg = json.loads(sys.argv[1])

def marker(path):
    def write():
        with open(path, "w") as f:
            f.write(str(os.getpid()))
    return write

async def handler(addr, sec, fn):
    async with rpc(addr, connection_args=sec.get_connection_args("client") if sec else {}) as r:
        await asyncio.wait_for(r.run(function=dumps(fn)), 5)

if arg["credentials"]:
    ways = {"certificate": ("tls", Security(tls_ca_file=arg["credentials"][0],
                                            tls_client_cert=arg["credentials"][1],
                                            tls_client_key=arg["credentials"][2], require_encryption=True))}
else:
    ways = {"plain tcp": ("tcp", None), "own certificate": ("tls", Security.temporary())}
for i, (kind, addr) in enumerate(arg["targets"]):
    for how, (scheme, sec) in ways.items():
        fn = marker(os.path.join(arg["dir"], f"{i}-{how}"))
        url = scheme + "://" + addr.split("://", 1)[1]
        try:
            if kind == "scheduler":
                with Client(url, security=sec, timeout=5) as c:
                    c.run(fn)
            else:
                asyncio.run(handler(url, sec, fn))
            error = ""
        except Exception as e:
            error = f"{type(e).__name__}: {e}"
        print(json.dumps({"target": f"{kind} {url}", "how": how, "ran": not error, "error": error[:200]}))
"""


@pytest.fixture(scope="module")
def cluster() -> Iterator[Executor]:
    """The sweep's local cluster, one worker, its scheduler on a port of this run's block."""
    port = free_tcp_port()
    with Executor(workers=1, port=port) as ex:
        assert ex.cluster is not None and ex.cluster.scheduler_address.endswith(f":{port}")
        yield ex


def _targets(ex: Executor) -> list[tuple[str, str]]:
    assert ex.client is not None and ex.cluster is not None
    workers = ex.client.scheduler_info()["workers"]
    return [("scheduler", ex.cluster.scheduler_address), *(("worker", a) for a in workers),
            *(("nanny", w["nanny"]) for w in workers.values())]


def _attack(d: Path, targets: list[tuple[str, str]], credentials: list[str] | None) -> list[dict[str, Any]]:
    d.mkdir()
    arg = {"dir": str(d), "targets": targets, "credentials": credentials}
    r = run([sys.executable, "-c", ATTACK, json.dumps(arg)], timeout=60, capture_output=True, text=True,
            cwd=ROOT)
    assert r.returncode == 0, r.stderr
    return [json.loads(line) for line in r.stdout.splitlines()]


@pytest.mark.system
def test_a_process_without_the_cluster_s_certificate_cannot_run_code_on_it(cluster: Executor,
                                                                            tmp_path: Path) -> None:
    """Another local process connects to the scheduler, the worker and its nanny, by plain TCP and by
    TLS with a certificate of its own: refused, and no file written. With the cluster's certificate it
    runs its function: the attempt is real and the marker would show."""
    targets = _targets(cluster)
    assert len(targets) == 3 and all(a.startswith("tls://127.0.0.1:") for _, a in targets)
    tried = _attack(tmp_path / "without", targets, None)
    assert len(tried) == 6
    ran = [t for t in tried if t["ran"]]
    assert not ran, ran
    assert not list((tmp_path / "without").iterdir())
    print(*(f"{t['target']} by {t['how']}: {t['error']}" for t in tried), sep="\n")
    assert all("CommClosedError" in t["error"] for t in tried), tried  # the connection closed on it

    assert cluster.cluster is not None
    sec = cluster.cluster.security  # (in memory: the cluster's own, made for it)
    files = []
    for name, pem in (("ca.pem", sec.tls_ca_file), ("cert.pem", sec.tls_client_cert),
                      ("key.pem", sec.tls_client_key)):
        (tmp_path / name).write_text(pem)
        (tmp_path / name).chmod(0o600)
        files.append(str(tmp_path / name))
    tried = _attack(tmp_path / "with", targets[:1], files)
    assert [t["ran"] for t in tried] == [True], tried
    assert len(list((tmp_path / "with").iterdir())) == 1


@pytest.mark.system
def test_nothing_answers_http_on_the_local_cluster(cluster: Executor) -> None:
    """The scheduler's HTTP server (/info, /json: the cluster's workers and tasks) and the worker's
    (/metrics), on the ports they were given: closed, connections refused."""
    assert cluster.cluster is not None and cluster.client is not None
    ports = {"/info": cluster.cluster.scheduler.http_server.port,
             "/json/counts.json": cluster.cluster.scheduler.http_server.port}
    for w in cluster.client.scheduler_info()["workers"].values():
        ports[f"/metrics {w['name']}"] = w["services"]["dashboard"]
    for path, port in ports.items():
        c = http.client.HTTPConnection("127.0.0.1", port, timeout=3)
        try:
            c.request("GET", path.split()[0])
            answer = f"HTTP {c.getresponse().status}"
        except ConnectionRefusedError:
            answer = "refused"
        finally:
            c.close()
        assert answer == "refused", f"{path} on 127.0.0.1:{port}: {answer}"


def test_a_plain_tcp_scheduler_is_warned_of_once(capsys: pytest.CaptureFixture[str]) -> None:
    """Not refused (a private network or an SSH tunnel may be the cluster's protection), but said, once."""
    from quadsitl.sweeps.executor import remote_security

    addr = f"tcp://127.0.0.1:{free_tcp_port()}"
    assert remote_security(addr) is None and remote_security(addr) is None
    err = capsys.readouterr().err
    assert err.count("warning") == 1 and f"{addr} is plain tcp://: whoever can reach" in err


_SPEC = "[run]\nduration = 0.5\n"


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--scheduler", "tls://127.0.0.1:1"], "needs the cluster's CA and this client's certificate: "
                                               "--tls-ca-file and --tls-cert (or Dask's config"),
        (["--scheduler", "tls://127.0.0.1:1", "--tls-ca-file", "{d}/ca.pem"], "certificate: --tls-cert"),
        (["--scheduler", "tls://127.0.0.1:1", "--tls-ca-file", "{d}/none.pem", "--tls-cert", "{d}/ca.pem"],
         "--tls-ca-file {d}/none.pem: no such file"),
        (["--scheduler", "tcp://127.0.0.1:1", "--tls-ca-file", "{d}/ca.pem", "--tls-cert", "{d}/ca.pem"],
         "is plain tcp://, not TLS: the certificates (--tls-ca-file, --tls-cert) are for a tls://"),
        (["--tls-ca-file", "{d}/ca.pem"], "are for a --scheduler; the local cluster makes its own"),
    ],
    ids=["tls without certificates", "tls without --tls-cert", "a file missing", "certificates for tcp",
         "certificates without a scheduler"],
)
def test_a_scheduler_s_certificates_are_checked_before_connecting(args: list[str], needle: str,
                                                                  tmp_path: Path,
                                                                  capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "spec.toml").write_text(_SPEC)
    (tmp_path / "ca.pem").write_text("not used: refused before it is read\n")
    argv = ["sweep", str(tmp_path / "spec.toml"), "--out", str(tmp_path / "out"), "--no-progress"]
    assert main(argv + [a.format(d=tmp_path) for a in args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("quadsitl sweep: error: ") and needle.format(d=tmp_path) in err, err


_MB = spec.MAX_SPEC_BYTES
_MAX = spec.MAX_FLIGHTS


@pytest.mark.parametrize(
    "text, needle",
    [
        (_SPEC + "#" * _MB, f"larger than {_MB} bytes, the most a spec can be"),
        ("[random]\nsamples = 1_000_000_000_000\nseed = { integers = [0, 3] }\n",
         f"1000000000000 flights (1000000000000 samples); a sweep flies at most {_MAX}"),
        (f"[random]\nsamples = {_MAX + 1}\nseed = {{ integers = [0, 3] }}\n", f"{_MAX + 1} flights"),
        ("[grid]\n" + "".join(f"{k} = [{', '.join(str(0.1 * i) for i in range(1, 21))}]\n"
                              for k in ("D1", "D2", "payload", "heading", "nu")),
         f"3200000 flights (20 D1 x 20 D2 x 20 payload x 20 heading x 20 nu x 1 samples); a sweep "
         f"flies at most {_MAX}"),
        ("[run]\nD1 = " + "[" * 5000 + "]" * 5000 + "\n", "nested deeper than a spec can be (8 levels"),
        ("[grid]\n'set.K1' = " + "[" * 12 + "1" + "]" * 12 + "\n", "values nested 14 deep; a spec nests at "
                                                                   "most 8"),
        ("[run]\nduration = 'caf\xe9'\n".encode("latin-1"), "not TOML: not UTF-8"),
    ],
    ids=["file size", "samples", "samples one over", "grid product", "nesting: the parser's",
         "nesting: the values'", "not UTF-8"],
)
def test_a_spec_is_bounded_before_anything_flies(text: str | bytes, needle: str, tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    """Its file's size, its flights (counted, not listed) and its nesting: refused with the limit, exit 2,
    no traceback, nothing written."""
    path = tmp_path / "spec.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("quadsitl sweep: error: ") and needle in err, err[:300]
    assert not (tmp_path / "out").exists()


def test_a_device_that_never_ends_is_read_only_to_the_limit(tmp_path: Path,
                                                           capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sweep", "/dev/zero", "--out", str(tmp_path / "out")]) == 2
    assert f"/dev/zero: larger than {spec.MAX_SPEC_BYTES} bytes" in capsys.readouterr().err


def test_the_limits_themselves_are_specs(tmp_path: Path) -> None:
    """A file of exactly the limit's size, and exactly MAX_FLIGHTS flights, are specs (the flights not
    built to count them)."""
    path = tmp_path / "spec.toml"
    path.write_text(_SPEC + "#" * (spec.MAX_SPEC_BYTES - len(_SPEC) - 1) + "\n")
    assert path.stat().st_size == spec.MAX_SPEC_BYTES and spec.load(path).fixed == {"duration": 0.5}
    sp = spec.parse({"grid": {"D1": [0.5, 1.0]}, "random": {"samples": spec.MAX_FLIGHTS // 2,
                                                            "seed": {"integers": [0, 3]}}})
    assert sp.samples * math.prod(len(v) for v in sp.grid.values()) == spec.MAX_FLIGHTS


def test_out_is_said_where_it_leads(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    """`--out ../x` from a subdirectory: written where it resolves (the user's own choice, outside the
    working directory or not), and said before anything is written. No flight flies here: each draw of a
    negative duration is a row with its error, no cluster started."""
    (tmp_path / "sub").mkdir()
    (tmp_path / "spec.toml").write_text("[random]\nsamples = 2\ndraw_seed = 4\n"
                                        "duration = { normal = [0.001, 100] }\n")  # both draws below 0
    monkeypatch.chdir(tmp_path / "sub")
    assert main(["sweep", "../spec.toml", "--out", "../x", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0] == f"quadsitl sweep: writing to {(tmp_path / 'x').resolve()}"
    assert (tmp_path / "x" / "results.parquet").exists() and not (tmp_path / "sub" / "x").exists()
    assert "must be positive" in (tmp_path / "x" / "results.csv").read_text()
