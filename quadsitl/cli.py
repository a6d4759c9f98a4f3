"""The `quadsitl` command: `fly` (a ground-station script on the three processes), `up` (the processes and
the ground-station shell), `run` (one in-process flight), `reproduce` (the paper's study), `sweep`,
`study embedded` (what the chip's choices cost), `tune`, `fw-report`."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from contextlib import AbstractContextManager
from pathlib import Path

from autopilot.params import ADAPT_LAWS, DEFAULT_PRESET, PRESETS
from harness.options import add_version
from harness.options import positive as _positive
from quadsitl.engines import options
from quadsitl.launch import fly, up


def add_scheduler_arguments(p: argparse.ArgumentParser) -> None:
    """--scheduler and the certificates a tls:// one asks of its clients (dask scheduler's own names)."""
    p.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="a running Dask scheduler (tls://HOST:PORT with the certificates below; tcp:// is "
                        "open to anyone who can reach it); default: a local cluster")
    p.add_argument("--tls-ca-file", type=Path, default=None, metavar="PEM",
                   help="the CA that signed the scheduler's and workers' certificates")
    p.add_argument("--tls-cert", type=Path, default=None, metavar="PEM", help="this client's certificate")
    p.add_argument("--tls-key", type=Path, default=None, metavar="PEM",
                   help="its private key (if not in --tls-cert's file)")


def _cluster_config(a: argparse.Namespace) -> AbstractContextManager[object]:
    """The certificate options as Dask's config, where the executor's Security reads them (a Dask
    config file may hold them instead)."""
    import dask

    from quadsitl.sweeps.executor import tls_config

    tls = tls_config(a.tls_ca_file, a.tls_cert, a.tls_key)
    if tls and a.scheduler is None:
        raise ValueError("--tls-ca-file, --tls-cert and --tls-key are for a --scheduler; the local cluster "
                         "makes its own certificate")
    return dask.config.set(tls)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="quadsitl", description=__doc__)
    add_version(ap)
    sub = ap.add_subparsers(dest="cmd", required=True, metavar="COMMAND")

    r = sub.add_parser("run", help="fly one headless run; writes DIR/summary.json and DIR/trace.csv")
    options.add_arguments(r)
    r.add_argument("--out", type=Path, default=Path("out/run"), metavar="DIR")

    f = sub.add_parser("fw-report", help="RAM and CPU use of the firmware on the MC9S12XDP512")
    f.add_argument("--preset", choices=sorted(PRESETS), default=DEFAULT_PRESET)
    f.add_argument("--adapt", choices=ADAPT_LAWS, default="alt")
    f.add_argument("--hash-size", type=int, default=None, help="CMAC slots per channel (default: preset)")
    options.add_chip_arguments(f)
    f.add_argument("--inner-hz", type=_positive, default=None,
                   help="the PIT's rate (default: the preset's); the outer loop at its share of it")
    f.add_argument("--duration", type=_positive, default=20.0,
                   help="seconds of flight (paper disturbance) over which the CPU load is measured")
    f.add_argument("--json", type=Path, default=None, metavar="FILE", help="also write the report as JSON")

    p = sub.add_parser("reproduce", help="run the study of Section 5; writes results, table, figures")
    p.add_argument("--quick", action="store_true", help="shorter runs (CI); under two minutes")
    p.add_argument("--out", type=Path, default=Path("out/reproduce"), metavar="DIR")
    p.add_argument("--workers", "--jobs", type=int, default=None, dest="workers",
                   help="the local cluster's workers (default: a core each)")
    add_scheduler_arguments(p)
    p.add_argument("--no-progress", action="store_true")

    w = sub.add_parser("sweep", help="fly a spec's grid and random draws on Dask; a table, statistics, plots")
    w.add_argument("spec", type=Path, metavar="SPEC.toml")
    w.add_argument("--out", type=Path, required=True, metavar="DIR")
    add_scheduler_arguments(w)
    w.add_argument("--workers", type=int, default=None,
                   help="the local cluster's workers (default: a core each)")
    w.add_argument("--traces", action="store_true", help="also write each flight's trace")
    w.add_argument("--no-progress", action="store_true")

    e = sub.add_parser("study", help="embedded: what each of the chip's choices costs the law; loop-rate: "
                                     "where Table 2's gains become stable")
    e.add_argument("which", choices=("embedded", "loop-rate"),
                   help="embedded: the chip's choices; loop-rate: where Table 2's gains become stable")
    e.add_argument("--out", type=Path, required=True, metavar="DIR")
    e.add_argument("--quick", action="store_true", help="60 s flights, two seeds a level (CI)")
    e.add_argument("--factor", action="append", default=None, metavar="NAME",
                   help="only this factor (repeatable; an unknown name is refused with the list)")
    e.add_argument("--workers", type=int, default=None,
                   help="the local cluster's workers (default: a core each)")
    add_scheduler_arguments(e)
    e.add_argument("--no-progress", action="store_true")

    t = sub.add_parser("tune", help="the inner loop's B^ for a loop rate (ZOH analysis) and its poles")
    t.add_argument("--inner-hz", type=_positive, required=True, help="the inner loop's rate")
    t.add_argument("--pole", type=float, default=0.5, help="where the auxiliary error's pole goes (-1, 1)")
    t.add_argument("--preset", choices=sorted(PRESETS), default=DEFAULT_PRESET, help="its K and Lambda")
    t.add_argument("--json", action="store_true", help='print {"b_hat": [...], "poles": [...], ...}')

    u = sub.add_parser("up", help="start quadsitl-sim and quadsitl-fw and open the ground-station shell")
    up.add_arguments(u)

    fl = sub.add_parser("fly", help="run a ground-station script on the three processes; summary and plot")
    fly.add_arguments(fl)
    return ap


def _cmd_run(a: argparse.Namespace) -> int:
    from quadsitl.engines import run
    from quadsitl.engines.config import trace_columns
    from quadsitl.engines.output import write_run

    cfg = options.config(a)
    summary, trace = run(cfg)
    write_run(a.out, summary, trace, columns=trace_columns(cfg.engine))
    rm = summary["rms_m"]
    state = f"UNSTABLE at t = {summary['t_unstable']:.2f} s" if summary["unstable"] else "stable"
    eng = f" firmware/{a.arith}/{a.sensors} sensors" if a.engine == "firmware" else ""
    print(
        f"{a.preset} {a.adapt}{eng} wind={a.wind}: {state}; RMS over last {a.window:g} s "
        f"X0 {rm['x'] * 100:.2f} cm, Y0 {rm['y'] * 100:.2f} cm, Z0 {rm['z'] * 100:.2f} cm; "
        f"{summary['sim_s']:.0f} s simulated at {summary['rtf']:.0f}x real time -> {a.out}"
    )
    if "fw" in summary:
        fw = summary["fw"]
        tick_ms = fw["tick_cycles_budget"] / fw["bus_hz"] * 1e3
        print(f"firmware ({cfg.adc_bits}-bit ATD, {cfg.weight_bits}-bit weights): RAM {fw['ram_bytes']} of "
              f"{fw['ram_limit_bytes']} bytes, CPU load {fw['cpu_load_max'] * 100:.1f}% worst / "
              f"{fw['cpu_load_mean'] * 100:.1f}% mean of the {tick_ms:g} ms tick, "
              f"{fw['overflows']} overflows")
    return 0


def _cmd_fw_report(a: argparse.Namespace) -> int:
    from dataclasses import replace

    from autopilot.params import preset
    from quadsitl.engines import run
    from quadsitl.engines.config import RunConfig, physics_step
    from quadsitl.engines.output import write_json
    from quadsitl.studies.fw_report import format_fw_report

    overrides: dict[str, object] = {"adapt": a.adapt}
    if a.hash_size is not None:
        overrides["hash_size"] = a.hash_size
    cp = preset(a.preset)
    f_inner = a.inner_hz if a.inner_hz is not None else cp.f_inner
    if a.inner_hz is not None:
        overrides |= cp.rate(f_inner)
    cfg = RunConfig(preset=a.preset, overrides=overrides, duration=a.duration, engine="firmware",
                    arith="fixed", window_s=min(30.0, a.duration), adc_bits=a.adc_bits,
                    weight_bits=a.weight_bits, dt_physics=physics_step(f_inner, "firmware"))
    summary, _ = run(cfg)
    # what the other scope of the update laws' Gamma-free terms costs, on the same flight
    scope = cfg.controller_params().scope
    other = "all" if scope == "active" else "active"
    alt_summary, _ = run(replace(cfg, overrides=cfg.overrides | {"scope": other}))
    print(format_fw_report(summary["fw"], a.preset, summary["cells"], a.adc_bits,
                           (scope, other, alt_summary["fw"])))
    if a.json is not None:
        write_json(a.json, summary["fw"])
    return 0


def _cmd_study(a: argparse.Namespace) -> int:
    if a.which == "loop-rate":
        if a.quick or a.factor:
            raise ValueError("--quick and --factor are the embedded study's; the loop-rate study flies "
                             "its 15 rates of 20 s each")
        from quadsitl.studies import loop_rate

        loop_rate.run_study(a.out, a.workers, a.scheduler, not a.no_progress)
        print(f"results: {a.out / 'results.md'}, figure {a.out / 'loop_rate.png'}")
        return 0
    from quadsitl.studies.embedded import run_study

    run_study(a.out, a.quick, a.workers, a.scheduler, not a.no_progress, a.factor)
    print(f"results: {a.out / 'results.md'}, table {a.out / 'results.parquet'}, figures in {a.out}")
    return 0


def _cmd_reproduce(a: argparse.Namespace) -> int:
    from quadsitl.studies.reproduce import reproduce

    reproduce(a.out, quick=a.quick, workers=a.workers, progress=not a.no_progress, scheduler=a.scheduler)
    print(f"results: {a.out / 'results.md'}, {a.out / 'results.json'}, figures in {a.out}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    try:
        if a.cmd == "run":
            return _cmd_run(a)
        if a.cmd == "fw-report":
            return _cmd_fw_report(a)
        if a.cmd == "up":
            return up.main(a)
        if a.cmd == "fly":
            return fly.main(a)
        if a.cmd == "tune":
            from autopilot.params import preset
            from quadsitl.studies import tune

            return tune.main(preset(a.preset), a.inner_hz, a.pole, a.json)
        with _cluster_config(a):
            if a.cmd == "study":
                return _cmd_study(a)
            if a.cmd == "sweep":
                from quadsitl.sweeps import sweep

                return sweep.main(a.spec, a.out, a.scheduler, a.workers, a.traces, not a.no_progress)
            return _cmd_reproduce(a)
    except (ValueError, OSError) as e:
        print(f"quadsitl {a.cmd}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
