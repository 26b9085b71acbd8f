"""Run a campaign on Dask: a LocalCluster by default, or an existing scheduler.

Each pending run is one task (:func:`twistwalk.campaign.runner.run_task`,
keyed by its run id). Results are gathered as they complete and each row is
committed to the store *before* it is counted by the progress bar. A run that
raised is an error row (the task returns it); a task that could not be run at
all (e.g. its workers kept dying: ``KilledWorker``) stores nothing, so the next
invocation runs it again. Ctrl-C stops the loop: the store keeps every row
committed until then, ``results.csv`` is rewritten and
:class:`CampaignInterrupted` is raised; the same command resumes.
"""

from __future__ import annotations

import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, TextIO

from twistwalk.campaign.errors import (
    CampaignError,
    CampaignInterrupted,
    MissingDependencyError,
    SpecError,
)
from twistwalk.campaign.runner import axis_options, run_task
from twistwalk.campaign.spec import CampaignSpec, RunSpec
from twistwalk.campaign.store import ResultStore

__all__ = ["CampaignSummary", "connect", "run_campaign"]

#: Step time used to check every run's options in the main process before any is sent.
_CHECK_STEP_TIME_S = 0.53


@dataclass(frozen=True)
class CampaignSummary:
    """What a campaign invocation did (JSON-ready through :meth:`to_dict`).

    Attributes
    ----------
    out_dir : str
        The campaign directory.
    spec_name, spec_hash : str
        The spec.
    total : int
        Runs of the spec.
    stored : int
        Rows in the store at the end (``== total`` when complete).
    new_rows : int
        Rows committed by this invocation.
    skipped : int
        Runs already stored when it started (resumed over).
    errors : int
        Error rows in the store.
    unfinished : tuple of (str, str)
        ``(run_id, reason)`` of tasks that could not run (not stored).
    workers : int
        Workers of the cluster used (0 if nothing was pending).
    wall_time_s : float
        Duration of this invocation.
    """

    out_dir: str
    spec_name: str
    spec_hash: str
    total: int
    stored: int
    new_rows: int
    skipped: int
    errors: int
    unfinished: tuple[tuple[str, str], ...]
    workers: int
    wall_time_s: float

    @property
    def complete(self) -> bool:
        """Whether every run of the spec is stored."""
        return self.stored == self.total

    @property
    def runs_per_s(self) -> float | None:
        """Runs committed by this invocation per wall second (None if it ran none)."""
        if self.new_rows == 0 or self.wall_time_s <= 0:
            return None
        return self.new_rows / self.wall_time_s

    def to_dict(self) -> dict[str, Any]:
        """Return the summary as a JSON-ready dict."""
        d = asdict(self)
        d["unfinished"] = [list(u) for u in self.unfinished]
        d["complete"] = self.complete
        d["runs_per_s"] = self.runs_per_s
        return d


def _import_distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise MissingDependencyError(
            "twistwalk campaign needs dask.distributed: pip install 'twistwalk[campaign]' "
            "(or pip install 'dask[distributed]' tqdm)"
        ) from None
    return distributed


def connect(workers: int | None = None, scheduler: str | None = None) -> tuple[Any, Any]:
    """Return ``(client, cluster)``: a new LocalCluster, or ``cluster=None`` for ``scheduler``.

    The LocalCluster has ``workers`` (default: the number of cores) worker
    processes of one thread each, on 127.0.0.1, without dashboard.
    """
    distributed = _import_distributed()
    if scheduler is not None:
        try:
            return distributed.Client(scheduler, timeout="20s"), None
        except (OSError, TimeoutError) as exc:
            raise CampaignError(
                f"--scheduler {scheduler!r}: cannot connect ({exc}); start it with "
                "`dask scheduler` and give its tcp://HOST:PORT address"
            ) from None
    n = workers or os.cpu_count() or 1
    if n < 1:
        raise CampaignError(f"--workers {workers!r} must be >= 1")
    cluster = distributed.LocalCluster(
        n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
        scheduler_port=0, dashboard_address=None,
    )  # fmt: skip
    return distributed.Client(cluster), cluster


def _check_runs(runs: list[RunSpec]) -> None:
    """Build every run's ScenarioOptions (axes only) so bad values fail before any run."""
    from twistwalk.errors import ParameterError
    from twistwalk.pipeline import ScenarioOptions

    for run in runs:
        try:
            ScenarioOptions(**axis_options(run, _CHECK_STEP_TIME_S))
        except (ParameterError, TypeError) as exc:
            raise SpecError(f"run {run.index} ({run.params}): {exc}") from None


class _Progress:
    """A tqdm bar on a terminal, plain lines (every ~10 %) otherwise."""

    def __init__(self, total: int, done: int, label: str, stream: TextIO | None) -> None:
        self.total, self.n, self.stream, self.label = total, done, stream, label
        self.t0, self.start_n, self.next_line = time.perf_counter(), done, 0
        self.bar = None
        if stream is not None and getattr(stream, "isatty", lambda: False)():
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=done, desc=label, unit="run", file=stream,
                            dynamic_ncols=True, smoothing=0.1)  # fmt: skip

    def update(self, errors: int) -> None:
        self.n += 1
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(errors=errors, refresh=False)
        elif self.stream is not None and (self.n >= self.next_line or self.n == self.total):
            el = time.perf_counter() - self.t0
            rate = (self.n - self.start_n) / el if el > 0 else 0.0
            eta = (self.total - self.n) / rate if rate > 0 else float("nan")
            self.stream.write(
                f"{self.label}: {self.n}/{self.total} runs stored ({errors} "
                f"errors), {el:.1f} s elapsed, ETA {eta:.0f} s\n"
            )
            self.stream.flush()
            self.next_line = self.n + max(1, self.total // 10)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _gather(
    client: Any, pending: list[RunSpec], store: ResultStore, progress: _Progress
) -> tuple[int, list[tuple[str, str]]]:
    """Submit the runs, commit each row as it completes; return (new rows, unfinished)."""
    distributed = _import_distributed()
    by_key = {f"twistwalk-run-{r.run_id}": r for r in pending}
    futures = [client.submit(run_task, r, key=k, pure=False) for k, r in by_key.items()]
    new, unfinished = 0, []
    errors = sum(1 for r in store.rows() if r["status"] == "error")
    for fut in distributed.as_completed(futures):
        run = by_key[fut.key]
        try:
            row = fut.result()
        except Exception as exc:  # the task itself failed (worker lost): nothing stored
            unfinished.append((run.run_id, " ".join(f"{type(exc).__name__}: {exc}".split())))
            continue
        finally:
            fut.release()
        if store.add(row):  # committed before it is counted
            new += 1
            errors += row["status"] == "error"
        progress.update(errors)
    return new, unfinished


def run_campaign(
    spec: CampaignSpec,
    out_dir: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    new: bool = False,
    stream: TextIO | None = None,
) -> CampaignSummary:
    """Run (or resume) ``spec`` into ``out_dir`` and return what was done.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.
    out_dir : str or Path
        Directory of the store (``results.sqlite``) and ``results.csv``.
    workers : int or None
        Worker processes of the LocalCluster (default: the number of cores).
    scheduler : str or None
        Address of an existing Dask scheduler (then ``workers`` is ignored).
    new : bool
        Move a store of another spec aside (``results.sqlite.<hash>``) and start anew.
    stream : file or None
        Progress output (a bar on a terminal, plain lines otherwise); ``None``: silent.

    Raises
    ------
    SpecMismatchError
        If ``out_dir`` holds another spec and ``new`` is false.
    CampaignInterrupted
        On Ctrl-C (the finished rows are kept).
    """
    t0 = time.perf_counter()
    runs = spec.runs()
    _check_runs(runs)
    store = ResultStore(out_dir)
    try:
        if new and store.stored_hash() not in (None, spec.spec_hash):
            store.archive()
        store.bind_spec(spec)
        done = store.done_ids()
        pending = [r for r in runs if r.run_id not in done]
        skipped = len(runs) - len(pending)
        new_rows, unfinished, n_workers = 0, [], 0
        if pending:
            new_rows, unfinished, n_workers = _execute(
                pending, store, len(runs), skipped, spec.name, workers, scheduler, stream
            )
        rows = store.rows()
        return CampaignSummary(
            str(out_dir), spec.name, spec.spec_hash, len(runs), len(rows), new_rows, skipped,
            sum(1 for r in rows if r["status"] == "error"), tuple(unfinished), n_workers,
            time.perf_counter() - t0,
        )  # fmt: skip
    except KeyboardInterrupt:
        n = store.count()
        raise CampaignInterrupted(
            f"interrupted: {n} of {len(runs)} runs are stored in {str(out_dir)!r}; run the "
            "same command again to resume",
            stored=n,
            total=len(runs),
        ) from None
    finally:
        store.write_csv(spec.axis_names)
        store.close()


def _execute(
    pending: list[RunSpec],
    store: ResultStore,
    total: int,
    skipped: int,
    label: str,
    workers: int | None,
    scheduler: str | None,
    stream: TextIO | None,
) -> tuple[int, list[tuple[str, str]], int]:
    client, cluster = connect(workers, scheduler)
    progress = _Progress(total, skipped, f"campaign {label}", stream)
    try:
        n_workers = len(client.nthreads())
        new_rows, unfinished = _gather(client, pending, store, progress)
        return new_rows, unfinished, n_workers
    finally:
        progress.close()
        client.close()
        if cluster is not None:
            cluster.close()
