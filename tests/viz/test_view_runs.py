"""What the 3D view says and shows about runs: texts, falls, several runs, the server's address."""

import json
import socket

import numpy as np
import pytest

from twistwalk.cli import main
from twistwalk.errors import ParameterError, ReferenceFileError
from twistwalk.viz import (
    LANE_SPACING_M,
    MeshcatView,
    ShownRun,
    build_scene,
    fall_banner,
    find_runs,
    inject_overlay,
    load_run,
    load_shown_run,
    run_texts,
    select_runs,
)

from .conftest import FALL_REASON, FALL_TIME_S, STEP_TIME_S, write_run_dir

meshcat = pytest.importorskip("meshcat")


# ----------------------------------------------------------------------------- texts
def test_run_texts_give_time_step_and_push_per_frame():
    t = np.array([0.0, 0.5, 0.6, 1.1, 1.2])
    force = np.zeros((5, 2))
    force[3] = (50.0, 2.5)
    samples = np.linspace(0.0, 1.2, 13)
    steps = (samples >= 0.53).astype(int) + (samples >= 1.06).astype(int)
    texts = run_texts("paper", t, 1.2, force, steps, samples)
    assert texts.lines == (
        "t = 0.000 s · step 1",
        "t = 0.500 s · step 1",
        "t = 0.600 s · step 2",
        "t = 1.100 s · step 3 · push 50 N",
        "t = 1.200 s · step 3",
    )
    assert texts.fall_from == -1 and texts.fall_text == ""
    # without steps: time only; frames held after the end say so
    held = run_texts("x", np.array([0.0, 1.0, 1.0]), 1.0, np.zeros((3, 2)))
    assert held.lines == ("t = 0.000 s", "t = 1.000 s", "t = 1.000 s · end of the run")


def test_fall_banner_shows_from_the_fall_or_from_the_last_recorded_frame():
    t = np.array([0.0, 0.5, 1.0, 1.153, 1.153])
    zero = np.zeros((5, 2))
    fell = run_texts("paper", t, 1.153, zero, fell=True, fall_time_s=0.9, fall_reason="why")
    assert fell.fall_from == 2
    assert fell.fall_text == "FELL at t = 0.900 s (why)"
    # the simulator stops at the fall: the fall time may be after the last sample
    late = run_texts("paper", t, 1.153, zero, fell=True, fall_time_s=1.154, fall_reason="tip")
    assert late.fall_from == 3
    assert late.fall_text == "FELL at t = 1.154 s (tip)"
    # a run that did not fall has no banner, whatever its summary's fall time
    assert run_texts("r", t, 1.153, zero, fell=False, fall_time_s=0.9).fall_from == -1
    assert fall_banner(None, "") == "FELL"


def test_the_step_shown_is_held_after_a_fall():
    """A touch of the falling robot may count as a landing in run.npz; the view holds the step."""
    samples = np.linspace(0.0, 1.5, 16)
    steps = (samples >= 0.55).astype(int) + (samples >= 1.25).astype(int)  # "step 3" while falling
    t = np.array([0.0, 0.6, 1.0, 1.3, 1.5])
    zero = np.zeros((5, 2))
    fell = run_texts("r", t, 1.5, zero, steps, samples, fell=True, fall_time_s=1.0)
    assert [line.split(" · ")[1] for line in fell.lines] == ["step 1", "step 2", "step 2",
                                                             "step 2", "step 2"]  # fmt: skip
    walked = run_texts("r", t, 1.5, zero, steps, samples, fell=False, fall_time_s=1.0)
    assert walked.lines[-1].endswith("step 3")


def test_inject_overlay_puts_the_script_before_the_end_of_the_body():
    page = inject_overlay("<html><body><p>x</p></body></html>")
    assert page.startswith("<html><body><p>x</p><script>")
    assert page.endswith("</script></body></html>")
    assert "twistwalk-overlay" in page


# ----------------------------------------------------------------------------- runs
def test_find_runs_one_run_or_subdirectories(tmp_path, run_dir, two_runs_dir):
    assert find_runs(run_dir) == ((run_dir.name, run_dir),)
    assert [name for name, _ in find_runs(two_runs_dir)] == ["paper", "remedy"]
    assert select_runs(two_runs_dir, "remedy") == (("remedy", two_runs_dir / "remedy"),)
    # a directory holding exactly one run in a subdirectory shows that one
    one = tmp_path / "one"
    write_run_dir(one / "only", load_run(run_dir))
    assert [name for name, _ in select_runs(one)] == ["only"]


def test_find_runs_errors_to_the_letter(tmp_path, two_runs_dir):
    empty = tmp_path / "empty"
    (empty / "figures").mkdir(parents=True)
    with pytest.raises(ReferenceFileError) as exc:
        find_runs(empty)
    assert str(exc.value) == (
        f"run directory '{empty}' holds no run: neither '{empty}/run.npz' nor a subdirectory "
        "with a run.npz (write one with 'twistwalk simulate --out DIR')"
    )
    with pytest.raises(ReferenceFileError) as exc:
        select_runs(two_runs_dir, "nope")
    assert str(exc.value) == (
        f"--run 'nope': no run of that name in '{two_runs_dir}'; choose one of: paper, remedy"
    )
    with pytest.raises(ReferenceFileError) as exc:
        find_runs(tmp_path / "missing")
    assert str(exc.value) == (
        f"run directory '{tmp_path}/missing' does not exist "
        "(write one with 'twistwalk simulate --out DIR')"
    )


def test_load_shown_run_reads_steps_and_the_fall(fall_dir, run_dir):
    run = load_shown_run(fall_dir)
    assert run.name == "fall"
    assert run.fell is True and run.fall_time_s == FALL_TIME_S
    assert run.fall_reason == FALL_REASON
    assert run.step_index[0] == 0 and run.step_index[-1] == int(FALL_TIME_S // STEP_TIME_S)
    walked = load_shown_run(run_dir, "remedy")
    assert walked.name == "remedy" and walked.fell is False and walked.fall_time_s is None
    # no summary.json: the fall is unknown, the motion still shows
    (run_dir.parent / "nosummary").mkdir(exist_ok=True)
    (run_dir.parent / "nosummary" / "run.npz").write_bytes((run_dir / "run.npz").read_bytes())
    assert load_shown_run(run_dir.parent / "nosummary").fell is None


def test_load_shown_run_rejects_a_bad_summary(tmp_path, run_dir):
    d = tmp_path / "r"
    d.mkdir()
    (d / "run.npz").write_bytes((run_dir / "run.npz").read_bytes())
    (d / "summary.json").write_text("{not json")
    with pytest.raises(ReferenceFileError) as exc:
        load_shown_run(d)
    assert str(exc.value) == (
        f"cannot read summary file '{d}/summary.json' (JSONDecodeError); "
        "re-run 'twistwalk simulate --out' to write it again"
    )
    (d / "summary.json").write_text(json.dumps({"fell": "yes"}))
    with pytest.raises(ReferenceFileError, match="are not a bool, a number and a text"):
        load_shown_run(d)


# ----------------------------------------------------------------------------- scene
class RecordingWindow:
    def __init__(self):
        self.commands = []

    def send(self, command):
        self.commands.append(command.lower())


def _record(runs, biped):
    window = RecordingWindow()
    info = build_scene(meshcat.Visualizer(window=window), runs, biped)
    return info, window.commands


def _tracks(commands):
    (anim,) = [c for c in commands if c["type"] == "set_animation"]
    return {
        a["path"]: {t["name"]: t["keys"] for t in a["clip"]["tracks"]} for a in anim["animations"]
    }


def _overlay(commands):
    (prop,) = [
        c for c in commands if c["type"] == "set_property" and c["path"] == "/meshcat/overlay"
    ]
    assert prop["property"] == "twistwalk_overlay"
    return prop["value"]


def test_two_runs_side_by_side_each_labelled_the_fall_held(biped, fall_dir, run_dir):
    runs = [load_shown_run(fall_dir, "paper"), load_shown_run(run_dir, "remedy")]
    info, commands = _record(runs, biped)
    assert info.run_names == ("paper", "remedy")
    assert info.lane_y_m == (0.0, LANE_SPACING_M)
    objects = {c["path"] for c in commands if c["type"] == "set_object"}
    assert {"/meshcat/labels/paper", "/meshcat/labels/remedy"} <= objects
    labels = [c for c in commands if c["type"] == "set_object" and "/labels/" in c["path"]]
    assert [c["object"]["textures"][0]["text"] for c in labels] == ["paper", "remedy"]
    tracks = _tracks(commands)
    paper = tracks["/meshcat/pinocchio/paper/visuals/left_foot_0"][".position"]
    remedy = tracks["/meshcat/pinocchio/remedy/visuals/left_foot_0"][".position"]
    assert len(paper) == len(remedy) == info.n_frames
    # each robot in its lane: the left foot 0.08 m left of its lane's centre line
    assert paper[0]["value"][1] == pytest.approx(0.08)
    assert remedy[0]["value"][1] == pytest.approx(0.08 + LANE_SPACING_M)
    # the shorter (fallen) run ends on its last recorded posture and holds it
    n_fall = int(np.ceil(FALL_TIME_S * 30 - 1e-9)) + 1
    assert info.n_frames > n_fall
    held = [k["value"] for k in paper[n_fall - 1 :]]
    assert all(v == held[0] for v in held)
    assert held[0] != paper[n_fall - 2]["value"]  # it moved until then
    # only the fallen run has a fall marker, shown from its fall frame on
    assert "/meshcat/fall/paper/disc" in tracks and "/meshcat/fall/remedy/disc" not in tracks
    shown = [k["value"] for k in tracks["/meshcat/fall/paper/disc"][".visible"]]
    assert shown.index(True) == n_fall - 1 and all(shown[n_fall - 1 :])
    overlay = _overlay(commands)
    assert [r["name"] for r in overlay["runs"]] == ["paper", "remedy"]
    first, second = overlay["runs"]
    assert first["fall_from"] == n_fall - 1 and second["fall_from"] == -1
    assert first["fall_text"] == f"FELL at t = 1.200 s ({FALL_REASON})"
    assert first["lines"][-1] == "t = 1.200 s · step 3 · end of the run"
    assert len(first["lines"]) == len(second["lines"]) == info.n_frames


def test_push_arrow_is_labelled_while_it_acts(biped, run_dir):
    info, commands = _record(load_shown_run(run_dir), biped)
    tracks = _tracks(commands)
    arrow = [k["value"] for k in tracks["/meshcat/push/arrow"][".visible"]]
    label = [k["value"] for k in tracks["/meshcat/push/label"][".visible"]]
    assert label == arrow and sum(label) == info.push_frames >= 2
    (obj,) = [
        c for c in commands if c["type"] == "set_object" and c["path"] == "/meshcat/push/label"
    ]
    assert obj["object"]["textures"][0]["text"] == "push 50 N"


def test_run_names_become_distinct_safe_node_names(biped, run_dir):
    a, b = load_shown_run(run_dir, "a b"), load_shown_run(run_dir, "a/b")
    info, commands = _record([a, b], biped)
    assert info.run_names == ("a b", "a/b")
    tracks = _tracks(commands)
    assert "/meshcat/pinocchio/a_b/visuals/torso_0" in tracks
    assert "/meshcat/pinocchio/a_b_1/visuals/torso_0" in tracks
    assert [r["name"] for r in _overlay(commands)["runs"]] == ["a b", "a/b"]


def test_build_scene_rejects_runs_with_one_name(biped, run_dir):
    run = load_shown_run(run_dir, "same")
    with pytest.raises(ParameterError, match=r"distinct names, got \['same', 'same'\]"):
        _record([run, run], biped)
    with pytest.raises(ParameterError, match="non-empty sequence of ShownRun"):
        _record([], biped)
    assert isinstance(run, ShownRun)


# ----------------------------------------------------------------------------- server
psutil = pytest.importorskip("psutil")


def _listening(pid):
    conns = psutil.Process(pid).net_connections(kind="inet")
    return {(c.laddr.ip, c.laddr.port) for c in conns if c.status == psutil.CONN_LISTEN}


def test_meshcat_server_listens_on_loopback_only():
    with MeshcatView() as view:
        listening = _listening(view.server.process.pid)
        port = view.server.web_port
        assert view.url == f"http://127.0.0.1:{port}/static/"
    assert ("127.0.0.1", port) in listening
    assert {ip for ip, _ in listening} == {"127.0.0.1"}, listening  # web and ZeroMQ
    assert len(listening) == 2


def test_meshcat_server_host_option_moves_the_web_server_only():
    """--host is honoured (127.0.0.2: another loopback address, so nothing leaves the machine)."""
    probe = socket.socket()
    try:
        probe.bind(("127.0.0.2", 0))
    except OSError:
        pytest.skip("127.0.0.2 is not a loopback address here")
    finally:
        probe.close()
    with MeshcatView(host="127.0.0.2") as view:
        listening = _listening(view.server.process.pid)
        port = view.server.web_port
        assert view.url == f"http://127.0.0.2:{port}/static/"
    assert ("127.0.0.2", port) in listening
    assert {ip for ip, p in listening if p != port} == {"127.0.0.1"}  # ZeroMQ stays local


def test_meshcat_server_rejects_a_bad_host():
    with pytest.raises(ParameterError) as exc:
        MeshcatView(host="a b")
    assert str(exc.value) == "--host 'a b' must be a host name or an IP address"


# ----------------------------------------------------------------------------- CLI
def _error_line(capsys):
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return err.rstrip("\n")


def test_cli_view_errors_to_the_letter(tmp_path, two_runs_dir, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["view", str(empty), "--html", str(tmp_path / "x.html")]) == 1
    assert _error_line(capsys) == (
        f"twistwalk: error: run directory '{empty}' holds no run: neither '{empty}/run.npz' "
        "nor a subdirectory with a run.npz (write one with 'twistwalk simulate --out DIR')"
    )
    assert (
        main(["view", str(two_runs_dir), "--run", "nope", "--html", str(tmp_path / "x.html")]) == 1
    )
    assert _error_line(capsys) == (
        f"twistwalk: error: --run 'nope': no run of that name in '{two_runs_dir}'; "
        "choose one of: paper, remedy"
    )
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "run.npz").write_bytes(b"\x93NUMPY random bytes, not a zip archive")
    assert main(["view", str(bad), "--html", str(tmp_path / "x.html")]) == 1
    assert _error_line(capsys) == (
        f"twistwalk: error: run file '{bad}/run.npz' is not a run: not an npz archive of arrays; "
        "give a directory written by 'twistwalk simulate --out DIR'"
    )
    np.savez(bad / "run.npz", t=np.zeros(3))
    assert main(["view", str(bad), "--html", str(tmp_path / "x.html")]) == 1
    assert _error_line(capsys) == (
        f"twistwalk: error: run file '{bad}/run.npz' is not a run: it lacks the key(s) "
        "['time_s', 'q9'] (it has ['t']); "
        "give a directory written by 'twistwalk simulate --out DIR'"
    )
    assert not (tmp_path / "x.html").exists()


def test_cli_view_reference_errors_to_the_letter(tmp_path, run_dir, capsys):
    rnd = tmp_path / "rnd.npz"
    rnd.write_bytes(bytes(range(256)) * 8)
    cases = [
        (rnd, f"reference file '{rnd}' is not an npz archive of arrays; "
              "give a reference gait file written by 'twistwalk optimize'"),
        (tmp_path, f"reference file '{tmp_path}' is a directory, not a file; "
                   "give a reference gait file written by 'twistwalk optimize'"),
        (run_dir / "run.npz", f"reference file '{run_dir}/run.npz' is a run (a run.npz of "
                              f"'twistwalk simulate'), not a reference gait; show it with "
                              f"'twistwalk view {run_dir}'"),
    ]  # fmt: skip
    for path, message in cases:
        assert main(["view", "--reference", str(path), "--html", str(tmp_path / "x.html")]) == 1
        line = _error_line(capsys)
        assert line == f"twistwalk: error: {message}"
        assert "pickle" not in line and "unsafe" not in line


def test_cli_view_html_of_two_runs_and_of_one_chosen(tmp_path, two_runs_dir, capsys):
    out = tmp_path / "two.html"
    assert main(["view", str(two_runs_dir), "--html", str(out)]) == 0
    text = capsys.readouterr().out.splitlines()
    assert text[0].startswith(f"wrote {out}: 2 runs of {two_runs_dir} side by side (paper, remedy)")
    assert text[1] == f"paper: FELL at t = 1.200 s ({FALL_REASON})"
    page = out.read_text()
    assert "<title>twistwalk: paper, remedy</title>" in page and "twistwalk-overlay" in page
    one = tmp_path / "one.html"
    assert main(["view", str(two_runs_dir), "--run", "remedy", "--html", str(one)]) == 0
    (line,) = capsys.readouterr().out.splitlines()  # remedy did not fall: no FELL line
    assert line.startswith(f"wrote {one}: run {two_runs_dir / 'remedy'}, ")
    assert "<title>twistwalk: remedy</title>" in one.read_text()
