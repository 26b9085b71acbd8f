"""Output directory checks, --overwrite's manifest, atomic writes and file modes."""

import json
import os
import stat

import numpy as np
import pytest

from twistwalk.pipeline.outputs import (
    OutputDirError,
    _atomic_write,
    check_output_dir,
    planned_files,
    remove_owned,
)


def test_planned_files_of_two_runs_without_figures():
    assert planned_files(["a", "b"], figures=False) == [
        "summary.json", "a/run.npz", "a/summary.json", "b/run.npz", "b/summary.json",
    ]  # fmt: skip


def test_check_refuses_an_earlier_file_of_the_plan_and_accepts_it_with_overwrite(tmp_path):
    files = planned_files(["a"], figures=False)
    check_output_dir(tmp_path / "new", files, overwrite=False)  # creatable
    assert not (tmp_path / "new").exists()  # the check creates nothing
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "run.npz").write_bytes(b"old")
    with pytest.raises(OutputDirError, match=r"holds an earlier run \(a/run.npz\)"):
        check_output_dir(tmp_path, files, overwrite=False)
    check_output_dir(tmp_path, files, overwrite=True)


def test_overwrite_removes_only_the_owned_files(tmp_path):
    owned = ["summary.json", "a/run.npz", "a/x.png", "b/run.npz", "../outside.txt"]
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    for rel in owned[1:4]:
        (tmp_path / rel).write_text("old")
    (tmp_path / "summary.json").write_text(json.dumps({"files": owned}))
    (tmp_path / "a" / "notes.txt").write_text("mine")  # the user's file, not in the manifest
    (tmp_path.parent / "outside.txt").write_text("never touched")
    removed = remove_owned(tmp_path)
    assert sorted(removed) == ["a/run.npz", "a/x.png", "b/run.npz", "summary.json"]
    assert (tmp_path / "a" / "notes.txt").read_text() == "mine"
    assert not (tmp_path / "b").exists()  # left empty: removed
    assert (tmp_path.parent / "outside.txt").read_text() == "never touched"


def test_atomic_write_follows_the_umask_and_leaves_nothing_on_failure(tmp_path):
    old = os.umask(0o027)
    try:
        _atomic_write(tmp_path / "x.npz", lambda fh: np.savez(fh, a=np.ones(2)), True)
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "x.npz").stat().st_mode) == 0o640

    def boom(fh):
        fh.write("half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        _atomic_write(tmp_path / "y.json", boom, False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.npz"]


def test_figures_drawn_in_parallel_are_the_serial_ones(tmp_path, monkeypatch):
    """write_runs draws every figure in forked workers: the same bytes as drawn one by one."""
    import filecmp
    import os

    from twistwalk.model import load_biped
    from twistwalk.pipeline import featured_options, run_scenario
    from twistwalk.pipeline import outputs as O

    biped = load_biped()
    opts = featured_options(steps=1, dt_s=1e-3, push=False)
    results = {"a": run_scenario(biped, None, opts),
               "b": run_scenario(biped, None, featured_options(steps=1, dt_s=2e-3))}  # fmt: skip
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    par = O.write_runs(results, tmp_path / "par", {"command": "test"})
    monkeypatch.setattr(os, "cpu_count", lambda: 1)
    ser = O.write_runs(results, tmp_path / "ser", {"command": "test"})
    pngs = [k for k in par if k.endswith(".png")]
    assert len(pngs) == 14 and sorted(pngs) == sorted(k for k in ser if k.endswith(".png"))
    assert all(filecmp.cmp(par[k], ser[k], shallow=False) for k in pngs)
