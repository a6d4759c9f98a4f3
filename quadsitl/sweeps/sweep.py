"""`quadsitl sweep SPEC.toml --out DIR`: the flights of a spec (quadsitl.sweeps.spec) on Dask, their table,
the statistics over the draws and the plots.

DIR gets results.parquet and results.csv (quadsitl.sweeps.results: a row a flight), summary.md (the table
grouped by the grid's axes: mean, std and p95 over the draws) and its figures, and with --traces a trace a
flight (traces/RUN_ID.csv). The same spec into the same DIR again flies only the flights not yet in the table,
so an interrupted sweep (Ctrl-C writes what has finished) resumes where it stopped; `session` says which
invocation flew a row.
"""

from __future__ import annotations

import hashlib
import signal
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quadsitl.engines.config import RunConfig, trace_columns
from quadsitl.sweeps import results, spec
from quadsitl.sweeps.executor import Executor, Progress

WRITE_EVERY_S = 2.0  # the table on disk at most this far behind the flights finished
SUMMARY_METRICS = ("rms_x_m", "rms_y_m", "rms_z_m", "max_abs_m")


@dataclass(frozen=True)
class Job:
    """A flight as a worker flies it."""

    run_id: str
    cfg: RunConfig
    trace: bool


def fly(job: Job) -> dict[str, Any]:
    """One flight on a worker: its figures and error ("" if it flew), and its trace if asked. Any failure
    of the flight is its row's error, never the sweep's end."""
    t0 = time.perf_counter()
    trace, error = None, ""
    try:
        from quadsitl.engines import run

        summary, tr = run(job.cfg, warm=False)  # the worker loaded the kernels when it joined
        out = results.metrics(summary)
        trace = tr if job.trace else None
    except Exception as e:  # a combination that cannot fly: said in its row
        out, error = results.no_metrics(), f"{type(e).__name__}: {e}"
    return out | {"flight_s": time.perf_counter() - t0, "error": error, "trace": trace}


@dataclass(frozen=True)
class Stats:
    """What a sweep did: its flights, those flown now, on how many workers, in what time."""

    flights: int
    in_table: int  # rows in the table now
    flown: int  # flights flown by this invocation
    workers: int
    wall_s: float  # from the first flight handed out to the last result in
    flight_s: float  # the flights' own time, summed over the workers
    errors: int
    interrupted: bool = False

    @property
    def overhead_s(self) -> float:
        """The workers' time not spent flying (scheduling, transfers, the wait on the last flights), a
        flight."""
        return max(0.0, self.wall_s * self.workers - self.flight_s) / self.flown if self.flown else 0.0


def _lost(job: Job, e: Exception) -> dict[str, Any]:
    """A flight the cluster could not fly (its workers kept dying on it): a row with the reason."""
    error = f"not flown: {type(e).__name__}: {e}"
    return results.no_metrics() | {"flight_s": 0.0, "error": error, "trace": None}


def main(spec_path: Path, out: Path, scheduler: str | None = None, workers: int | None = None,
         traces: bool = False, progress: bool = True) -> int:
    """The command: 0 when every flight is in the table, 130 if interrupted by Ctrl-C or SIGTERM (the
    table resumes)."""
    signal.signal(signal.SIGTERM, signal.default_int_handler)  # a batch system's stop is a Ctrl-C
    out = out.resolve()
    st = sweep(spec_path, out, scheduler, workers, traces, progress)
    if st.interrupted:
        print(f"\nquadsitl sweep: interrupted; {st.in_table} of {st.flights} flights in "
              f"{out / results.PARQUET}: the same command again flies the rest", flush=True)
        return 130
    if st.flown:
        print(f"quadsitl sweep: {st.flown} flights in {st.wall_s:.1f} s on {st.workers} workers "
              f"({st.flown / max(st.wall_s, 1e-9) * 60:.1f} a minute); the executor's own time "
              f"{st.overhead_s:.3f} s a flight; table {out / results.PARQUET}, summary {out / 'summary.md'}",
              flush=True)
    if st.errors:
        print(f"quadsitl sweep: {st.errors} flights could not fly: their rows say why", flush=True)
    return 0


def sweep(spec_path: Path, out: Path, scheduler: str | None = None, workers: int | None = None,
          traces: bool = False, progress: bool = True) -> Stats:
    """Fly what the spec has and the table in `out` has not; the table and the summary written. Where
    that is, is said (resolved: `--out ../x` or a symlink may lead outside the working directory, which is
    the user's to choose; a spec cannot choose it)."""
    sp = spec.load(spec_path)
    out = out.resolve()
    print(f"quadsitl sweep: writing to {out}", flush=True)
    flights = sp.flights()
    rows = results.read(out)
    done = {r["run_id"] for r in rows}
    session = 1 + max((int(r.get("session") or 0) for r in rows), default=0)
    jobs: list[Job] = []
    waiting: dict[str, dict[str, Any]] = {}  # run_id: the row's options, until its figures come
    for f in flights:
        row = {"run_id": "", "session": session, "draw": f.draw, **spec.options(f)}
        try:
            cfg = spec.config(f)
        except ValueError as e:  # a combination the command line refuses: a row, no flight
            row["run_id"] = hashlib.sha256(" ".join(f.argv).encode()).hexdigest()[:16]
            if row["run_id"] not in done:
                done.add(row["run_id"])
                rows.append(row | results.no_metrics() | {"flight_s": 0.0, "error": f"ValueError: {e}"})
            continue
        row["run_id"] = rid = spec.run_id(cfg)
        if rid in done or rid in waiting:  # flown already (or the same flight twice in the spec)
            continue
        waiting[rid] = row
        jobs.append(Job(rid, cfg, traces))
    print(f"quadsitl sweep: {len(flights)} flights, {len(flights) - len(jobs)} in {out / results.PARQUET} "
          f"already, {len(jobs)} to fly", flush=True)
    if traces:
        (out / "traces").mkdir(parents=True, exist_ok=True)
    flown_s, n_flown, n_workers, wall = 0.0, 0, 1, 0.0
    try:
        results.write(out, rows)
        if jobs:  # (none: every flight is in the table already, no cluster to start)
            with Executor(scheduler, workers) as ex:
                n_workers = ex.n_workers
                bar = Progress(len(jobs), progress)
                wall0 = last_write = time.perf_counter()
                for job, got in ex.map(fly, jobs, _lost):
                    trace = got.pop("trace")
                    flown_s += got["flight_s"]
                    n_flown += 1
                    if trace is not None:
                        _write_trace(out / "traces" / f"{job.run_id}.csv", trace, job.cfg.engine)
                    rows.append(waiting.pop(job.run_id) | got)
                    bar.step(job.run_id)
                    if time.perf_counter() - last_write > WRITE_EVERY_S:
                        results.write(out, rows)
                        last_write = time.perf_counter()
                wall = time.perf_counter() - wall0
    except KeyboardInterrupt:
        results.write(out, rows)
        return Stats(len(flights), len(rows), n_flown, n_workers, wall, flown_s, 0, interrupted=True)
    results.write(out, rows)
    write_summary(out, sp, rows)
    return Stats(len(flights), len(rows), n_flown, n_workers, wall, flown_s,
                 sum(1 for r in rows if r.get("error")))


def _write_trace(path: Path, trace: np.ndarray, engine: str) -> None:
    from quadsitl.engines.output import write_trace

    write_trace(path, trace, trace_columns(engine))


# --------------------------------------------------------------------------------------------- summary
def write_summary(out: Path, sp: spec.Spec, rows: Sequence[dict[str, Any]]) -> None:
    """summary.md: the table by grid point (mean, std, p95 over the draws), and the figures."""
    axes = list(sp.grid)
    flown = [r for r in rows if not r.get("error")]
    lines = ["# Sweep summary", "",
             f"{len(rows)} flights ({len(rows) - len(flown)} could not fly), {sp.samples} draw(s) a grid "
             f"point" + (f" of {', '.join(sp.random)}" if sp.random else "") + ".", ""]
    if sp.fixed:
        lines += ["Fixed: " + ", ".join(f"{k} = {v}" for k, v in sp.fixed.items()) + ".", ""]
    head = [*axes, "n", "unstable", *(f"{m} mean / std / p95" for m in SUMMARY_METRICS)]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for key, group in results.groups(flown, axes).items():
        cells = [str(v) for v in key] + [str(len(group)), str(sum(bool(r["unstable"]) for r in group))]
        for m in SUMMARY_METRICS:
            mean, std, p95 = results.spread([r[m] for r in group])
            cells.append(f"{mean:.4g} / {std:.2g} / {p95:.4g}")
        lines.append("| " + " | ".join(cells) + " |")
    figures = _figures(out, axes, flown)
    if figures:
        lines += ["", *(f"![{f.stem}]({f.name})" for f in figures)]
    (out / "summary.md").write_text("\n".join(lines) + "\n")


def _figures(out: Path, axes: Sequence[str], rows: Sequence[dict[str, Any]]) -> list[Path]:
    """Each metric against each grid axis (the mean, and a band from the 5th to the 95th percentile over
    everything else), and a heatmap of each metric's mean for every pair of axes."""
    if not rows or not axes:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    made = []
    for ax_name in axes:
        levels = list(dict.fromkeys(r[ax_name] for r in rows))
        fig, axs = plt.subplots(1, len(SUMMARY_METRICS), figsize=(4 * len(SUMMARY_METRICS), 3.2))
        for a, m in zip(axs, SUMMARY_METRICS, strict=True):
            stats = [results.finite([r[m] for r in rows if r[ax_name] == lv]) for lv in levels]
            x = np.arange(len(levels))
            mean = [float(np.mean(s)) if len(s) else np.nan for s in stats]
            lo = [float(np.percentile(s, 5)) if len(s) else np.nan for s in stats]
            hi = [float(np.percentile(s, 95)) if len(s) else np.nan for s in stats]
            a.fill_between(x, lo, hi, alpha=0.3, label="p5-p95")
            a.plot(x, mean, "o-", label="mean")
            a.set_xticks(x, [str(v) for v in levels])
            a.set_xlabel(ax_name)
            a.set_title(m)
        axs[0].legend()
        fig.tight_layout()
        path = out / f"by_{_file(ax_name)}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        made.append(path)
    for i, a1 in enumerate(axes):
        for a2 in axes[i + 1:]:
            l1 = list(dict.fromkeys(r[a1] for r in rows))
            l2 = list(dict.fromkeys(r[a2] for r in rows))
            fig, axs = plt.subplots(1, len(SUMMARY_METRICS), figsize=(4 * len(SUMMARY_METRICS), 3.4))
            for a, m in zip(axs, SUMMARY_METRICS, strict=True):
                grid = np.array([[_mean([r[m] for r in rows if r[a1] == v1 and r[a2] == v2]) for v2 in l2]
                                 for v1 in l1])
                im = a.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
                a.set_xticks(range(len(l2)), [str(v) for v in l2])
                a.set_yticks(range(len(l1)), [str(v) for v in l1])
                a.set_xlabel(a2)
                a.set_ylabel(a1)
                a.set_title(f"{m} (mean)")
                fig.colorbar(im, ax=a)
            fig.tight_layout()
            path = out / f"heat_{_file(a1)}_{_file(a2)}.png"
            fig.savefig(path, dpi=90)
            plt.close(fig)
            made.append(path)
    return made


def _mean(values: Sequence[Any]) -> float:
    v = results.finite(values)
    return float(v.mean()) if len(v) else np.nan


def _file(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in name)
