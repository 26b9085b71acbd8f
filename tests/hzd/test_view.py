"""RABBIT's run file and 3D view: run.npz against Pinocchio, the scene, the HTML, the CLI.

The run (4 steps with the paper's push, no Poincaré Jacobians) is made once through the
library (``run_rabbit``), with the session's small gait.
"""

import base64
import re
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

from twistwalk.cli import main
from twistwalk.errors import ReferenceFileError
from twistwalk.hzd.scenario import RabbitScenario, run_rabbit
from twistwalk.hzd.view import Q_E_NAMES, load_rabbit_run

STEPS = 4


@pytest.fixture(scope="module")
def run(gait, tmp_path_factory):
    out = tmp_path_factory.mktemp("rabbit_view") / "run"
    r = run_rabbit(steps=STEPS, out=out, gait=gait, scenario=RabbitScenario(poincare_steps=()))
    assert not r.walk.fell, r.walk.fall_reason
    return out, r


@pytest.fixture(scope="module")
def arrays(run):
    with np.load(run[0] / "run.npz", allow_pickle=False) as npz:
        return {k: npz[k] for k in npz.files}


def _feet(rabbit, q_e):
    """World (x, z) of the left and right foot points, by Pinocchio's kinematics."""
    d = rabbit.pin_model.createData()
    pin.framesForwardKinematics(rabbit.pin_model, d, q_e)
    return {
        side: d.oMf[fid].translation[[0, 2]].copy()
        for side, fid in zip(("left", "right"), rabbit.foot_frame_ids, strict=True)
    }


def test_run_file_is_written_with_its_keys(run, arrays):
    out, r = run
    assert out / "run.npz" in r.files
    assert str(arrays["robot"]) == "rabbit" and str(arrays["engine"]) == "hybrid"
    assert tuple(arrays["q_e_names"]) == Q_E_NAMES
    n = arrays["time_s"].size
    assert arrays["q_e"].shape == arrays["v_e"].shape == (n, 7)
    assert np.all(np.diff(arrays["time_s"]) > 0)
    assert len(arrays["stance_foot_x_m"]) == len(arrays["impact_time_s"]) == STEPS
    # the legs alternate: step k has the left leg in stance for even k
    sides = np.where(arrays["step_index"] % 2 == 0, "left", "right")
    assert np.array_equal(arrays["stance_side"], sides)
    assert np.array_equal(np.unique(arrays["step_index"]), np.arange(STEPS))


def test_stance_foot_stands_where_the_file_says_during_its_step(rabbit, arrays):
    for q_e, side, k in zip(
        arrays["q_e"], arrays["stance_side"], arrays["step_index"], strict=True
    ):
        foot = _feet(rabbit, q_e)[str(side)]
        assert foot == pytest.approx([arrays["stance_foot_x_m"][k], 0.0], abs=1e-9)
    assert np.all(np.diff(arrays["stance_foot_x_m"]) > 0.2)  # it walks forward


def test_both_feet_on_the_ground_at_every_impact(rabbit, arrays):
    t, x_foot = arrays["time_s"], arrays["stance_foot_x_m"]
    for k, t_imp in enumerate(arrays["impact_time_s"]):
        (i,) = np.flatnonzero(np.abs(t - t_imp) < 1e-12)
        feet = _feet(rabbit, arrays["q_e"][i])
        landing = "right" if k % 2 == 0 else "left"
        leaving = "left" if landing == "right" else "right"
        assert feet[leaving] == pytest.approx([x_foot[k], 0.0], abs=1e-9)
        assert feet[landing][1] == pytest.approx(0.0, abs=1e-9)
        if k + 1 < STEPS:  # the landing foot is the next step's stance foot
            assert feet[landing][0] == pytest.approx(x_foot[k + 1], abs=1e-9)
            assert arrays["step_index"][i] == k + 1


def test_joint_columns_follow_the_stance_leg_and_rates_match_positions(run, arrays):
    walk = run[1].walk
    for k, step in enumerate(walk.steps):
        rows = arrays["step_index"] == k
        q = arrays["q_e"][rows][: len(step.t_s)]
        stance, swing = (slice(3, 5), slice(5, 7)) if k % 2 == 0 else (slice(5, 7), slice(3, 5))
        assert np.array_equal(q[:, 2], step.x[:, 0])
        assert np.array_equal(q[:, stance], step.x[:, 1:3])
        assert np.array_equal(q[:, swing], step.x[:, 3:5])
    # v_e is the rate of q_e: central differences inside each step
    t, q, v = arrays["time_s"], arrays["q_e"], arrays["v_e"]
    same = (arrays["step_index"][:-2] == arrays["step_index"][2:]) & (np.diff(t, 2) < 1e-9)
    dq = (q[2:] - q[:-2]) / (t[2:] - t[:-2])[:, None]
    assert np.max(np.abs(dq[same] - v[1:-1][same])) < 0.02 * np.max(np.abs(v))


def test_push_is_stored_in_its_window(run, arrays):
    sc = run[1].scenario
    t, force = arrays["time_s"], arrays["hip_force_world_N"]
    on = (t >= sc.push_start_s) & (t < sc.push_start_s + sc.push_duration_s)
    assert on.sum() > 50
    assert np.all(force[on] == np.asarray(sc.push_force_n)) and np.all(force[~on] == 0.0)
    assert bool(arrays["push_applied"]) and tuple(arrays["push_force_n"]) == sc.push_force_n


# ----------------------------------------------------------------------------- scene
@pytest.fixture(scope="module")
def meshcat():
    return pytest.importorskip("meshcat")


def _visual_links(urdf):
    root = ET.parse(urdf).getroot()
    return [link.get("name") for link in root.findall("link") if link.find("visual") is not None]


class _Recorder:
    """Stands in for meshcat's ViewerWindow: records the lowered commands."""

    def __init__(self):
        self.commands = []

    def send(self, command):
        self.commands.append(command.lower())


def _tracks(commands):
    (anim,) = [c for c in commands if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    return anim, {p: {t["name"]: t["keys"] for t in c["tracks"]} for p, c in clips.items()}


def test_scene_places_each_tibia_between_its_knee_and_foot(run, rabbit, meshcat):
    from twistwalk.hzd.view import build_rabbit_scene

    motion = load_rabbit_run(run[0])
    rec = _Recorder()
    info = build_rabbit_scene(meshcat.Visualizer(window=rec), motion, fps=30.0, model=rabbit)
    objects = {c["path"] for c in rec.commands if c["type"] == "set_object"}
    links = _visual_links(rabbit.urdf)
    assert len(links) == 5 and set(info.link_names) == set(links)
    for link in links:
        assert f"/meshcat/pinocchio/visuals/{link}_0" in objects
    assert {"/meshcat/ground", "/meshcat/push/arrow/shaft"} <= objects
    assert len([p for p in objects if p.startswith("/meshcat/footprints/")]) == STEPS
    anim, tracks = _tracks(rec.commands)
    assert anim["options"]["play"] is True
    assert 0 < info.push_frames < info.n_frames
    d = rabbit.pin_model.createData()
    knee = {s: rabbit.pin_model.getFrameId(f"{s}_knee") for s in ("left", "right")}
    for side, y in (("left", 0.08), ("right", -0.08)):
        keys = tracks[f"/meshcat/pinocchio/visuals/{side}_tibia_0"][".position"]
        assert len(keys) == info.n_frames
        for k in (0, info.n_frames // 2, info.n_frames - 1):
            t = keys[k]["time"] / 30.0 + motion.time_s[0]
            q = np.array([np.interp(t, motion.time_s, motion.q_e[:, j]) for j in range(7)])
            pin.framesForwardKinematics(rabbit.pin_model, d, q)
            knee_xz = d.oMf[knee[side]].translation[[0, 2]]
            mid = 0.5 * (knee_xz + _feet(rabbit, q)[side])  # the tibia's middle
            assert keys[k]["value"] == pytest.approx([mid[0], y, mid[1]], abs=1e-9)


def test_a_fall_in_the_summary_is_marked(run, rabbit, meshcat, tmp_path):
    import json
    import shutil

    from twistwalk.hzd.view import build_rabbit_scene

    d = tmp_path / "fell"
    shutil.copytree(run[0], d)
    summary = json.loads((d / "summary.json").read_text())
    summary["walk"].update(fell=True, fall_reason="stance foot slips at t=2.9 s")
    (d / "summary.json").write_text(json.dumps(summary))
    motion = load_rabbit_run(d)
    assert motion.fell and motion.fall_reason.startswith("stance foot slips")
    rec = _Recorder()
    info = build_rabbit_scene(meshcat.Visualizer(window=rec), motion, model=rabbit)
    objects = {c["path"] for c in rec.commands if c["type"] == "set_object"}
    assert {"/meshcat/fall/disc", "/meshcat/fall/label"} <= objects
    assert info.texts[0].fall_from == info.n_frames - 1
    assert not load_rabbit_run(run[0]).fell


def _embedded(html):
    umsgpack = pytest.importorskip("umsgpack")
    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def test_html_export_holds_the_robot_and_its_animation(run, rabbit, tmp_path, meshcat):
    from twistwalk.hzd.view import export_rabbit_html

    res = export_rabbit_html(load_rabbit_run(run[0]), tmp_path / "rabbit.html")
    html = res.path.read_text()
    assert "<title>twistwalk: RABBIT" in html and not re.search(r"<script[^>]+src=", html)
    commands = _embedded(html)
    objects = {c["path"] for c in commands if c["type"] == "set_object"}
    for link in _visual_links(rabbit.urdf):
        assert f"/meshcat/pinocchio/visuals/{link}_0" in objects
    _, tracks = _tracks(commands)
    assert set(res.scene.robot_paths) | {"/meshcat/push/arrow", "/meshcat/push/label"} == set(
        tracks
    )
    assert len(tracks["/meshcat/push/arrow"][".visible"]) == res.scene.n_frames


# ----------------------------------------------------------------------------- CLI
def test_cli_view_rabbit_html(run, tmp_path, capsys, meshcat):
    out = tmp_path / "v.html"
    assert main(["view", "--robot", "rabbit", str(run[0]), "--html", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out and out.stat().st_size > 500_000


@pytest.mark.parametrize(
    "make, message",
    [
        ("missing", "run directory '{d}' does not exist"),
        ("biped7", "is not a RABBIT run but a biped7 run"),
        ("empty", "has no run.npz"),
    ],
)
def test_cli_view_rabbit_refuses_in_one_line(tmp_path, capsys, make, message):
    d = tmp_path / "r"
    if make != "missing":
        d.mkdir()
    if make == "biped7":
        np.savez(d / "run.npz", time_s=np.linspace(0, 1, 5), q9=np.zeros((5, 9)))
    assert main(["view", "--robot", "rabbit", str(d), "--html", str(tmp_path / "x.html")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("twistwalk: error: ") and err.count("\n") == 1
    assert message.format(d=d) in err
    with pytest.raises(ReferenceFileError):
        load_rabbit_run(d)


def test_cli_view_rabbit_refuses_a_flag_it_does_not_read(run, capsys):
    assert main(["view", "--robot", "rabbit", str(run[0]), "--reference", "g.npz"]) == 1
    err = capsys.readouterr().err
    assert "--reference does not apply to this robot" in err and err.count("\n") == 1


# ----------------------------------------------------------------------------- browser
@pytest.mark.browser
def test_exported_rabbit_page_shows_the_animated_robot(run, rabbit, tmp_path, meshcat):
    from tests.viz import test_browser as tb
    from twistwalk.hzd.view import export_rabbit_html

    tb._require_chromium()
    res = export_rabbit_html(load_rabbit_run(run[0]), tmp_path / "rabbit.html")
    profile = tmp_path / "profile"
    profile.mkdir()
    b = tb.Chromium(profile, tb.OFFLINE_FLAGS)
    try:
        b.open_page()
        b.navigate(res.path.resolve().as_uri())
        tb.check_page(b, _visual_links(rabbit.urdf))
        assert {u.split(":", 1)[0] for u in b.requested_urls()} <= {"file", "data"}
    finally:
        b.close()
