"""FigureDrawer: the figures drawn in worker processes from the moment a run ends, same bytes."""

import json
import multiprocessing
from types import SimpleNamespace

import numpy as np
import pytest

from tests.viz.test_figure_pixels import FIGURE_KWARGS, synthetic_run
from twistwalk.pipeline import outputs as O
from twistwalk.viz.plots import FIGURES


def _result(**summary):
    """What the figure jobs read of a ScenarioResult, around the synthetic run."""
    conv = FIGURE_KWARGS["convergence_joint1.png"]
    values = {
        "fall_time_s": 2.912, "tolerance_settling_s": conv["tolerance_settling_s"],
        "tol_q_rad": conv["tol_q_rad"], "tol_v_rad_s": conv["tol_v_rad_s"], "layer_left_any": 1.0,
    }  # fmt: skip
    values.update(summary)
    return SimpleNamespace(
        summary=values, options=SimpleNamespace(boundary_layer=0.1), run=synthetic_run()
    )


def test_workers_draw_the_bytes_drawn_here():
    with O.FigureDrawer(workers=2) as par, O.FigureDrawer(workers=1) as ser:
        assert par.parallel and not ser.parallel
        for d in (par, ser):
            d.submit("a", _result())
            d.submit("b", _result(fall_time_s=None, layer_left_any=None))
        got = {k: (par.pngs(k), ser.pngs(k)) for k in ("a", "b")}
    for a, b in got.values():
        assert list(a) == list(b) == list(FIGURES)  # every figure, in FIGURES order
        assert all(a[n] == b[n] and a[n].startswith(b"\x89PNG") for n in FIGURES)
    assert got["a"][0]["phase_portraits.png"] != got["b"][0]["phase_portraits.png"]  # the note
    assert not multiprocessing.active_children()  # the workers ended with the drawer


def test_a_failing_figure_raises_in_pngs_and_the_workers_end():
    bad = _result()
    bad.run = {k: v for k, v in bad.run.items() if k != "skeleton_m"}
    with pytest.raises(KeyError, match="skeleton_m"):
        with O.FigureDrawer(workers=2) as drawer:
            drawer.submit("bad", bad)
    with O.FigureDrawer(workers=2) as drawer:
        drawer.submit("bad", _result())
        drawer._jobs["bad"][0] = ("stick_diagram.png", drawer._pool.apply_async(O._draw_png, (
            ("stick_diagram.png", {"time_s": np.zeros(3)}, {}),)))  # fmt: skip
        with pytest.raises(KeyError):
            drawer.pngs("bad")
    assert not multiprocessing.active_children()


def test_the_warm_up_draws_without_error():
    for job in O._warm_up_jobs():
        assert O._draw_png(job).startswith(b"\x89PNG")


def test_simulate_draws_the_figures_it_would_draw_serially(tmp_path, capsys):
    """The CLI's early drawer writes the PNG bytes that drawing them afterwards gives."""
    from twistwalk.cli import main
    from twistwalk.pipeline.records import RunRecord

    out = tmp_path / "run"
    code = main(["simulate", "--steps", "1", "--dt", "1e-3", "--out", str(out)])
    capsys.readouterr()
    assert code in (0, 3)
    assert not multiprocessing.active_children()
    top = json.loads((out / "summary.json").read_text())
    assert len(top["runs_order"]) == 2
    for name in top["runs_order"]:
        summary = json.loads((out / name / "summary.json").read_text())
        with np.load(out / name / "run.npz") as npz:
            arrays = dict(npz)
        keep = ~arrays.pop("post_fall")
        n = int(keep.sum())
        cut = {k: v[:n] if v.ndim and len(v) == len(keep) else v for k, v in arrays.items()}
        res = SimpleNamespace(
            summary=summary,
            options=SimpleNamespace(boundary_layer=summary["controller"]["boundary_layer"]),
            run=RunRecord.from_npz(cut),
        )
        with O.FigureDrawer(workers=1) as drawer:
            drawer.submit(name, res)
            serial = drawer.pngs(name)
        assert sorted(serial) == sorted(f for f in summary["files"] if f.endswith(".png"))
        for fig, data in serial.items():
            assert (out / name / fig).read_bytes() == data, (name, fig)


def test_simulate_failing_run_ends_the_workers(tmp_path, capsys, monkeypatch):
    from twistwalk import pipeline
    from twistwalk.cli import main

    def boom(*args, **kwargs):
        raise RuntimeError("simulator broke")

    monkeypatch.setattr(pipeline, "run_scenario", boom)
    with pytest.raises(RuntimeError, match="simulator broke"):
        main(["simulate", "--steps", "1", "--out", str(tmp_path / "x")])
    assert not multiprocessing.active_children()
    assert not (tmp_path / "x").exists()
