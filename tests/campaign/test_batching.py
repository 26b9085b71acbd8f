"""Chunked campaign tasks: order and rows kept, a failing run is its own error row, runs/s.

The Dask runs use a small spec of 1-step walks (8 runs, 4 of them error rows: a
negative friction coefficient fails in the simulator) on LocalClusters of 1 and 2
workers, with chunks of 1 and 3 runs; their rows must equal each other and the
serial in-process rows of :func:`run_task`, every column but the wall time.
"""

import json
import multiprocessing
import threading
from types import SimpleNamespace

import pytest

from twistwalk.campaign import CampaignSpec, ResultStore, dask_exec, run_campaign, runner
from twistwalk.campaign.dask_exec import CampaignSummary, chunked, default_chunk_size, warm_runs
from twistwalk.campaign.errors import CampaignError, SpecError
from twistwalk.campaign.store import peek_store

MIXED = {
    "name": "mixed", "steps": 1, "controllers": ["paper", "zmp-remedy"],
    "grid": {"push_fx_N": [0.0, 100.0], "friction_coefficient": [0.7, -1.0]},
    "base": {"push_start_s": 0.7},
}  # fmt: skip
NOT_COMPARED = ("wall_time_s", "worker", "finished_utc", "traceback")


def compared(row):
    """A row as stored (JSON round trip), without the fields that are not compared."""
    row = json.loads(json.dumps(row, sort_keys=True))
    return {k: v for k, v in row.items() if k not in NOT_COMPARED}


def stored_rows(out):
    store = ResultStore(out)
    try:
        return [compared(r) for r in store.rows()]
    finally:
        store.close()


@pytest.fixture(scope="module")
def mixed():
    return CampaignSpec.from_dict(MIXED)


@pytest.fixture(scope="module")
def serial_rows(mixed):
    rows = []
    for run in mixed.runs():
        row = compared(runner.run_task(run))
        row.pop("params")  # the store's rows carry it decoded: same values
        rows.append(row)
    return rows


@pytest.fixture(scope="module")
def dask_runs(mixed, tmp_path_factory):
    """(summary, rows) of the mixed spec: 1 worker, chunks of 1; 2 workers, chunks of 3."""
    out = {}
    for workers, chunk in ((1, 1), (2, 3)):
        d = tmp_path_factory.mktemp(f"mixed-w{workers}-c{chunk}")
        out[(workers, chunk)] = (run_campaign(mixed, d, workers=workers, chunk_size=chunk),
                                 stored_rows(d))  # fmt: skip
    return out


def test_chunks_are_consecutive_runs_in_spec_order(mixed):
    runs = mixed.runs()
    for size in range(1, len(runs) + 2):
        chunks = chunked(runs, size)
        assert [r for c in chunks for r in c] == runs
        assert all(len(c) == size for c in chunks[:-1]) and 1 <= len(chunks[-1]) <= size
    assert [len(c) for c in chunked(runs, 3)] == [3, 3, 2]


def test_default_chunk_size():
    assert default_chunk_size(476, 2) == 4  # push-map on 2 workers: 119 tasks
    assert default_chunk_size(12, 2) == 1  # smoke: a task per run
    assert default_chunk_size(0, 1) == 1
    assert default_chunk_size(64, 2) == 2
    with pytest.raises(CampaignError, match="needs runs >= 0, workers >= 1"):
        default_chunk_size(10, 0)


def test_a_bad_chunk_size_is_refused_naming_it(mixed, tmp_path):
    for bad in (0, -2, 1.5, True):
        with pytest.raises(CampaignError, match=r"chunk_size=.* must be a whole number >= 1"):
            run_campaign(mixed, tmp_path, chunk_size=bad)
    assert peek_store(tmp_path) == (None, set())


def test_a_chunk_returns_its_runs_rows_in_order_a_failing_run_is_its_own_error(mixed, serial_rows):
    runs = mixed.runs()
    chunk = (runs[3], runs[1], runs[2], runs[4])  # error, ok, error, ok: not spec order
    rows = runner.run_chunk(chunk)
    assert [r["run_id"] for r in rows] == [r.run_id for r in chunk]
    assert [r["status"] for r in rows] == ["error", "ok", "error", "ok"]
    message = "ParameterError: friction_coefficient must be finite and >= 0, got -1.0"
    assert rows[0]["error"] == rows[2]["error"] == message
    for row, run in zip(rows, chunk, strict=True):
        got = compared(row)
        got.pop("params")
        assert got == serial_rows[run.index]


@pytest.mark.parametrize("case", [(1, 1), (2, 3)])
def test_rows_equal_serial_rows_whatever_the_workers_and_chunks(dask_runs, serial_rows, case):
    summary, rows = dask_runs[case]
    assert [r["index"] for r in rows] == list(range(8))
    assert [{k: v for k, v in r.items() if k != "params"} for r in rows] == serial_rows
    assert [r["status"] for r in rows] == ["ok", "ok", "error", "error"] * 2
    workers, chunk = case
    assert (summary.workers, summary.chunk_size, summary.tasks) == (workers, chunk, -(-8 // chunk))
    assert summary.complete and summary.unfinished == () and summary.errors == 4


def test_rows_of_1_and_2_workers_are_identical(dask_runs):
    assert dask_runs[(1, 1)][1] == dask_runs[(2, 3)][1]


def test_runs_per_s_is_new_rows_over_the_whole_invocation(dask_runs):
    for summary, _ in dask_runs.values():
        assert summary.runs_per_s > 0
        assert summary.runs_per_s == summary.new_rows / summary.wall_time_s
        # the invocation's wall time holds the cluster start and warm-up, not only the runs
        assert summary.wall_time_s > summary.run_time_s / summary.workers > 0
        d = json.loads(json.dumps(summary.to_dict()))
        assert d["runs_per_s"] == summary.runs_per_s and d["chunk_size"] == summary.chunk_size


def test_runs_per_s_is_none_without_new_rows():
    s = CampaignSummary("d", "n", "h", 4, 4, 0, 4, 0, (), 0, 0.3)
    assert s.runs_per_s is None and s.to_dict()["runs_per_s"] is None
    with pytest.raises(CampaignError, match="negative"):
        CampaignSummary("d", "n", "h", 4, 4, -1, 4, 0, (), 0, 0.3)


class _FakeFuture:
    def __init__(self, key, value):
        self.key, self._value = key, value

    def result(self):
        if isinstance(self._value, Exception):
            raise self._value
        return self._value

    def release(self):
        pass


class _FakeClient:
    """Runs run_chunk in-process; the chunk holding ``lost`` fails as a lost worker."""

    def __init__(self, lost, swap=False):
        self.lost, self.swap = lost, swap

    def submit(self, fn, chunk, key, pure):
        if self.lost in chunk:
            return _FakeFuture(key, RuntimeError("KilledWorker: worker died"))
        rows = [{"run_id": r.run_id, "index": r.index, "controller": r.controller,
                 "params": r.params, "status": "ok", "error": None, "metrics": {"i": r.index},
                 "wall_time_s": 0.5} for r in chunk]  # fmt: skip
        return _FakeFuture(key, rows[::-1] if self.swap else rows)


class _Count:
    def __init__(self):
        self.n = 0

    def update(self, errors):
        self.n += 1


def test_a_lost_chunk_leaves_its_runs_unfinished_and_stores_the_others(
    mixed, tmp_path, monkeypatch
):
    monkeypatch.setattr(dask_exec, "_import_distributed",
                        lambda: SimpleNamespace(as_completed=iter))  # fmt: skip
    runs = mixed.runs()
    store = ResultStore(tmp_path)
    store.bind_spec(mixed)
    progress = _Count()
    new, unfinished, run_time = dask_exec._gather(
        _FakeClient(lost=runs[4]), chunked(runs, 3), store, progress
    )
    assert (new, progress.n, run_time) == (5, 5, 2.5)  # counted per run, not per chunk
    assert [u[0] for u in unfinished] == [r.run_id for r in runs[3:6]]
    assert {u[1] for u in unfinished} == {"RuntimeError: KilledWorker: worker died"}
    assert [r["index"] for r in store.rows()] == [0, 1, 2, 6, 7]
    assert [r["metrics"] for r in store.rows()] == [{"i": i} for i in (0, 1, 2, 6, 7)]
    with pytest.raises(CampaignError, match="returned rows of other runs"):
        dask_exec._gather(_FakeClient(lost=None, swap=True), chunked(runs, 3), store, progress)
    store.close()


def test_warm_worker_builds_every_tuning_a_run_needs(mixed):
    runner._tuning_cached.cache_clear()
    runs = mixed.runs()
    warm = warm_runs(runs)
    assert [r.controller for r in warm] == ["paper", "zmp-remedy"]
    info = runner.warm_worker(warm)
    assert info["warm_s"] > 0
    misses = runner._tuning_cached.cache_info().misses
    assert misses >= 1
    for run in runs:
        runner.run_options(run, runner.worker_state()[1].step_time_s)
    assert runner._tuning_cached.cache_info().misses == misses


def test_the_authority_report_is_computed_only_where_the_run_reads_it():
    from twistwalk.pipeline import ScenarioOptions, featured_options

    _, reference = runner.worker_state()
    paper = ScenarioOptions(steps=1)
    tuning = runner._tuning(paper)
    assert runner.row_authority(paper, tuning) is None  # run_scenario(report_authority=False)
    for opts in (ScenarioOptions(steps=1, initial_error_rad=0.05), featured_options(steps=1)):
        report = runner.row_authority(opts, runner._tuning(opts))
        assert len(report["authority"]["per_joint_rad_s2"]) == 6 and "all_fit" in report


def test_a_spec_refused_by_the_checks_closes_the_early_cluster_and_binds_nothing(tmp_path):
    bad = CampaignSpec.from_dict({"name": "bad", "steps": 1, "controllers": ["paper"],
                                  "grid": {"initial_error_rad": [0.0, -0.1]}})  # fmt: skip
    with pytest.raises(SpecError, match=r"run 1 .*initial_error_rad=-0.1 must be a finite"):
        run_campaign(bad, tmp_path, workers=1)
    assert peek_store(tmp_path) == (None, set())
    assert not [t for t in threading.enumerate() if t.name == "twistwalk-cluster-start"]
    assert not multiprocessing.active_children()  # the workers started early were closed
