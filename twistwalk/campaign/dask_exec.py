"""Run a campaign on Dask: a LocalCluster by default, or an existing scheduler.

The pending runs, in spec order, are cut into chunks of consecutive runs (see
:func:`default_chunk_size`); each chunk is one task
(:func:`twistwalk.campaign.runner.run_chunk`) that returns one row per run, in
order. Before its first chunk every worker builds its state once
(:func:`~twistwalk.campaign.runner.warm_worker`: imports, robot, reference, the
tunings of the spec's controllers), while the main process checks the runs.
Results are gathered as they complete and the rows of a chunk are committed to
the store (one transaction) *before* they are counted by the progress bar, one
count per run. A run that raised is an error row (the task returns it, the
chunk's other rows are unaffected); a task that could not be run at all (e.g.
its workers kept dying: ``KilledWorker``) stores nothing for its runs, so the
next invocation runs them again. Ctrl-C stops the loop: the store keeps every row
committed until then, ``results.csv`` is rewritten and
:class:`CampaignInterrupted` is raised; the same command resumes.
"""

from __future__ import annotations

import os
import threading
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
from twistwalk.campaign.robots import backend
from twistwalk.campaign.runner import axis_options, model_scales, run_chunk, warm_worker
from twistwalk.campaign.spec import CampaignSpec, RunSpec
from twistwalk.campaign.store import ResultStore, peek_store
from twistwalk.robots.registry import DEFAULT_ROBOT

__all__ = ["CampaignSummary", "chunked", "connect", "default_chunk_size", "run_campaign"]

#: Step time used to check every run's options in the main process before any is sent.
_CHECK_STEP_TIME_S = 0.53
#: Default chunking: about this many tasks per worker ...
TASKS_PER_WORKER = 16
#: ... of at most this many runs (a chunk of push-map's longest runs takes about 1 s:
#: the last chunks leave a short tail, and the Dask overhead of ~5 ms a task is < 1 %).
MAX_DEFAULT_CHUNK = 4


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
        Duration of this invocation (:func:`run_campaign` from its call to its
        summary: checks, cluster start, warm-up, runs and store; not the report).
    chunk_size : int
        Runs per Dask task (0 if nothing was pending).
    tasks : int
        Dask tasks of runs submitted.
    run_time_s : float
        Sum of the new rows' own ``wall_time_s`` (time inside the runs, every worker).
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
    chunk_size: int = 0
    tasks: int = 0
    run_time_s: float = 0.0

    def __post_init__(self) -> None:
        counts = ("total", "stored", "new_rows", "skipped", "errors", "workers", "chunk_size",
                  "tasks")  # fmt: skip
        bad = [k for k in counts if getattr(self, k) < 0]
        if bad or not self.wall_time_s >= 0 or not self.run_time_s >= 0:
            raise CampaignError(f"CampaignSummary: negative {bad or 'time'} in {self!r}")

    @property
    def complete(self) -> bool:
        """Whether every run of the spec is stored."""
        return self.stored == self.total

    @property
    def runs_per_s(self) -> float | None:
        """Rows committed by this invocation per second of its wall time (None if none).

        The wall time is the whole invocation's (:attr:`wall_time_s`), not the
        runs' own time (:attr:`run_time_s`), so start-up and the tail count.
        """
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


def default_chunk_size(n_runs: int, n_workers: int) -> int:
    """Return the runs per task for ``n_runs`` runs on ``n_workers`` workers.

    About :data:`TASKS_PER_WORKER` tasks per worker, of 1 to :data:`MAX_DEFAULT_CHUNK`
    runs (push-map on 2 workers: 4; smoke: 1).
    """
    if n_runs < 0 or n_workers < 1:
        raise CampaignError(f"default_chunk_size({n_runs}, {n_workers}): needs runs >= 0, "
                            "workers >= 1")  # fmt: skip
    return max(1, min(MAX_DEFAULT_CHUNK, n_runs // (n_workers * TASKS_PER_WORKER)))


def chunked(runs: list[RunSpec], size: int) -> list[tuple[RunSpec, ...]]:
    """Cut ``runs`` into consecutive chunks of ``size`` runs (the last one shorter), in order."""
    return [tuple(runs[i : i + size]) for i in range(0, len(runs), size)]


def warm_runs(runs: list[RunSpec]) -> tuple[RunSpec, ...]:
    """Return the first run of every (controller, simulated robot) pair: what a warm-up tunes."""
    first: dict[tuple[str, tuple[float, float]], RunSpec] = {}
    for run in runs:
        first.setdefault((run.controller, model_scales(run)), run)
    return tuple(first.values())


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

    if runs and runs[0].robot != DEFAULT_ROBOT:  # a spec's runs share one robot
        backend(runs[0].robot).check_runs(runs)
        return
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
    client: Any, chunks: list[tuple[RunSpec, ...]], store: ResultStore, progress: _Progress
) -> tuple[int, list[tuple[str, str]], float]:
    """Submit the chunks, commit each chunk's rows as it completes.

    Returns (new rows, unfinished (run id, reason), sum of the new rows' wall time).
    """
    distributed = _import_distributed()
    by_key = {f"twistwalk-chunk-{c[0].run_id}-{len(c)}": c for c in chunks}
    futures = [client.submit(run_chunk, c, key=k, pure=False) for k, c in by_key.items()]
    new, unfinished, run_time = 0, [], 0.0
    errors = sum(1 for r in store.rows() if r["status"] == "error")
    for fut in distributed.as_completed(futures):
        chunk = by_key[fut.key]
        try:
            rows = fut.result()
        except Exception as exc:  # the task itself failed (worker lost): nothing stored
            why = " ".join(f"{type(exc).__name__}: {exc}".split())
            unfinished.extend((run.run_id, why) for run in chunk)
            continue
        finally:
            fut.release()
        if [r["run_id"] for r in rows] != [run.run_id for run in chunk]:
            raise CampaignError(f"task {fut.key} returned rows of other runs")  # a bug
        for row, added in zip(rows, store.add_many(rows), strict=True):  # committed, then counted
            if added:
                new += 1
                errors += row["status"] == "error"
                run_time += row.get("wall_time_s") or 0.0
            progress.update(errors)
    return new, unfinished, run_time


class _ClusterStart:
    """Connect (and start every worker's warm-up) in a thread, while the caller goes on.

    :meth:`result` returns ``(client, cluster, warm futures)`` or raises what
    connecting raised; :meth:`close` closes whatever was started.
    """

    def __init__(self, workers: int | None, scheduler: str | None, warm: tuple[RunSpec, ...]):
        self._out: dict[str, Any] = {}
        self._thread = threading.Thread(target=self._start, args=(workers, scheduler, warm),
                                        name="twistwalk-cluster-start", daemon=True)  # fmt: skip
        self._thread.start()

    def _start(self, workers: int | None, scheduler: str | None, warm: tuple) -> None:
        try:
            client, cluster = connect(workers, scheduler)
            self._out["started"] = (client, cluster, [])
            for address in client.nthreads():  # one warm-up per worker, before its chunks
                fut = client.submit(warm_worker, warm, workers=[address],
                                    allow_other_workers=False, pure=False)  # fmt: skip
                self._out["started"][2].append(fut)
        except BaseException as exc:  # raised again by result()
            self._out["error"] = exc

    def result(self) -> tuple[Any, Any, list[Any]]:
        self._thread.join()
        if "error" in self._out:
            self.close()
            raise self._out["error"]
        return self._out["started"]

    def close(self) -> None:
        self._thread.join()
        client, cluster, _ = self._out.pop("started", (None, None, None))
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()


def run_campaign(
    spec: CampaignSpec,
    out_dir: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    new: bool = False,
    stream: TextIO | None = None,
    chunk_size: int | None = None,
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
    chunk_size : int or None
        Runs per Dask task (default: :func:`default_chunk_size`). The rows do not
        depend on it, nor on the number of workers.

    Raises
    ------
    SpecMismatchError
        If ``out_dir`` holds another spec and ``new`` is false.
    CampaignInterrupted
        On Ctrl-C (the finished rows are kept).
    """
    t0 = time.perf_counter()
    if chunk_size is not None and (isinstance(chunk_size, bool) or not isinstance(chunk_size, int)
                                   or chunk_size < 1):  # fmt: skip
        raise CampaignError(f"chunk_size={chunk_size!r} must be a whole number >= 1")
    runs = spec.runs()
    starting = _start_early(spec, runs, out_dir, new, workers, scheduler)
    try:
        _check_runs(runs)  # while the workers start
        store = ResultStore(out_dir)
    except BaseException:
        if starting is not None:
            starting.close()
        raise
    try:
        if new and store.stored_hash() not in (None, spec.spec_hash):
            store.archive()
        store.bind_spec(spec)
        done = store.done_ids()
        pending = [r for r in runs if r.run_id not in done]
        skipped = len(runs) - len(pending)
        counts: tuple[int, list[tuple[str, str]], int, int, int, float] = (0, [], 0, 0, 0, 0.0)
        if pending:
            if starting is None:
                starting = _ClusterStart(workers, scheduler, warm_runs(pending))
            counts = _execute(pending, store, len(runs), skipped, spec.name, starting,
                              chunk_size, stream)  # fmt: skip
        new_rows, unfinished, n_workers, size, tasks, run_time = counts
        rows = store.rows()
        return CampaignSummary(
            str(out_dir), spec.name, spec.spec_hash, len(runs), len(rows), new_rows, skipped,
            sum(1 for r in rows if r["status"] == "error"), tuple(unfinished), n_workers,
            time.perf_counter() - t0, size, tasks, run_time,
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
        if starting is not None:
            starting.close()
        store.write_csv(spec.axis_names)
        store.close()


def _start_early(
    spec: CampaignSpec,
    runs: list[RunSpec],
    out_dir: str | Path,
    new: bool,
    workers: int | None,
    scheduler: str | None,
) -> _ClusterStart | None:
    """Start the cluster before the checks when the store (read only) leaves runs to do.

    Not when the directory holds another spec without ``new`` (that is refused).
    """
    stored, done = peek_store(out_dir)
    if stored not in (None, spec.spec_hash) and not new:
        return None
    pending = [r for r in runs if stored != spec.spec_hash or r.run_id not in done]
    return _ClusterStart(workers, scheduler, warm_runs(pending)) if pending else None


def _execute(
    pending: list[RunSpec],
    store: ResultStore,
    total: int,
    skipped: int,
    label: str,
    starting: _ClusterStart,
    chunk_size: int | None,
    stream: TextIO | None,
) -> tuple[int, list[tuple[str, str]], int, int, int, float]:
    """Run ``pending`` on the started cluster.

    Returns (new rows, unfinished, workers, chunk size, tasks, the rows' run time).
    """
    client, _, warm = starting.result()
    progress = _Progress(total, skipped, f"campaign {label}", stream)
    try:
        n_workers = len(client.nthreads())
        size = chunk_size or default_chunk_size(len(pending), max(1, n_workers))
        chunks = chunked(pending, size)
        new_rows, unfinished, run_time = _gather(client, chunks, store, progress)
        return new_rows, unfinished, n_workers, size, len(chunks), run_time
    finally:
        progress.close()
        for fut in warm:
            fut.release()
