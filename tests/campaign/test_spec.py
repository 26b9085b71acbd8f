"""Specs, presets, controller registry, store: the parts that need no cluster."""

import numpy as np
import pytest

from twistwalk.campaign import (
    CampaignSpec,
    NotAvailableError,
    ResultStore,
    SpecError,
    SpecMismatchError,
    load_spec,
    preset,
)
from twistwalk.campaign.controllers import CONTROLLERS, PD_LAYER, controller, pd_gains
from twistwalk.campaign.runner import METRIC_COLUMNS
from twistwalk.campaign.store import csv_columns
from twistwalk.control.twisting import boundary_layer_law


def small(**over):
    d = {"name": "t", "steps": 1, "controllers": ["paper"], "grid": {"push_fx_N": [0.0, 10.0]}}
    d.update(over)
    return CampaignSpec.from_dict(d)


def test_smoke_preset_has_12_runs_with_unique_stable_ids():
    spec = preset("smoke")
    runs = spec.runs()
    assert len(runs) == 12
    assert len({r.run_id for r in runs}) == 12
    assert [r.run_id for r in preset("smoke").runs()] == [r.run_id for r in runs]
    assert spec.spec_hash == preset("smoke").spec_hash
    assert spec.axis_names == ("push_fx_N", "push_phase")


def test_push_map_covers_both_directions_and_the_compared_controllers():
    spec = preset("push-map")
    fx = spec.grid[0].values
    assert min(fx) == -200.0 and max(fx) == 200.0 and 0.0 in fx
    assert spec.controllers == ("paper", "paper-cf", "implicit-cf", "pd")
    assert len(spec.runs()) == 17 * 7 * 4


NOMINAL = {"mu1": 12.0, "mu2": 24.0, "N": 9.0, "boundary_layer": 0.1}


@pytest.mark.parametrize(
    ("name", "law", "eps", "feasible"),
    [
        ("paper", "boundary-layer", 0.1, False),
        ("paper-cf", "boundary-layer", 0.1, True),
        ("bl-1e-2", "boundary-layer", 0.01, False),
        ("bl-1e-2-cf", "boundary-layer", 0.01, True),
        ("bl-1e-3", "boundary-layer", 0.001, False),
        ("bl-1e-3-cf", "boundary-layer", 0.001, True),
        ("sign", "sign", 0.1, False),
        ("sign-cf", "sign", 0.1, True),
        ("implicit", "implicit", 0.1, False),
        ("implicit-cf", "implicit", 0.1, True),
    ],
)
def test_every_law_with_and_without_the_projection_is_registered(name, law, eps, feasible):
    over = controller(name).overrides(NOMINAL)
    assert over == {"law": law, "boundary_layer": eps, "contact_feasible": feasible}


def test_the_registry_holds_each_law_once():
    keys = [
        tuple(sorted(controller(n).overrides(NOMINAL).items()))
        for n in CONTROLLERS
        if n != "zmp-remedy"  # paper-cf with the ZMP margin fixed
    ]
    assert len(keys) == len(set(keys)) == 13  # featured-h: featured without its h


def test_the_featured_controller_is_simulate_s_default_and_refuses_its_fields_as_axes():
    from twistwalk.featured import FEATURED

    assert controller("featured").overrides(NOMINAL) == FEATURED
    assert FEATURED["authority_gains"] is True and FEATURED["dt_s"] == 2e-4
    with pytest.raises(SpecError, match="dt_s is set by controller 'featured'"):
        small(controllers=["featured"], grid={"dt_s": [1e-3]})


def test_hash_changes_with_the_spec_and_run_ids_with_the_run():
    a, b = small(), small(steps=2)
    assert a.spec_hash != b.spec_hash
    assert {r.run_id for r in a.runs()}.isdisjoint({r.run_id for r in b.runs()})


def test_random_samples_are_seeded():
    d = {"random": {"samples": 3, "seed": 7, "ranges": {"friction_coefficient": [0.3, 0.9]}}}
    a, b, c = small(**d), small(**d), small(random={**d["random"], "seed": 8})
    pa = [p["friction_coefficient"] for p in a.points()]
    assert pa == [p["friction_coefficient"] for p in b.points()]
    assert pa != [p["friction_coefficient"] for p in c.points()]
    assert len(a.runs()) == 2 * 3 and all(0.3 <= v <= 0.9 for v in pa)


def test_toml_file_round_trip(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(
        'name = "f"\nsteps = 2\ncontrollers = ["paper", "pd"]\n'
        "[base]\npush_duration_s = 0.05\n[grid]\npush_fx_N = [0, 20]\n"
    )
    spec = load_spec(f)
    assert len(spec.runs()) == 4 and dict(spec.base) == {"push_duration_s": 0.05}
    assert CampaignSpec.from_dict(spec.to_dict()).spec_hash == spec.spec_hash


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (
            {"grid": {"pushfx": [1.0]}},
            "[grid] pushfx: unknown axis 'pushfx' (known: actuator_lag_s, angle_noise_rad, ",
        ),
        ({"grid": {"push_fx_N": []}}, "[grid] push_fx_N: the list of values is empty"),
        ({"grid": {"push_fx_N": [1.0, 1.0]}}, "[grid] push_fx_N: values [1.0, 1.0] repeat"),
        (
            {"grid": {"boundary_layer": [0.1]}},
            "spec 't': boundary_layer is set by controller "
            "'paper'; remove it from the spec or the controller list",
        ),
        (
            {"controllers": ["nope"]},
            "controller 'nope' is not registered (known: bl-1e-2, bl-1e-2-cf, bl-1e-3, "
            "bl-1e-3-cf, featured, featured-h, implicit, implicit-cf, paper, paper-cf, pd, sign, "
            "sign-cf, zmp-remedy)",
        ),
        (
            {"grid": {"push_phase": [0.1], "push_start_s": [1.0]}},
            "spec 't': push_phase and push_start_s exclude each other",
        ),
        ({"steps": 0}, "spec 't': steps = 0 must be a whole number >= 1"),
        (
            {"grid": {"mass_scale": [0.0, 1.0]}},
            "[grid] mass_scale: mass_scale = 0.0 must be a scale factor > 0",
        ),
        ({"grid": {"law": ["sign"]}}, "[grid] law: unknown axis 'law'"),
        ({"colour": 1}, "spec: unknown key(s) colour"),
    ],
)
def test_bad_specs_are_refused_with_their_message(data, message):
    with pytest.raises(SpecError) as exc:
        small(**data)
    assert str(exc.value).startswith(message)


def test_initial_error_and_model_uncertainty_presets():
    ie = preset("initial-error")
    assert ie.axis_names == ("initial_error_rad", "push")
    assert ie.grid[0].values == (0.0, 0.025, 0.05, 0.1, 0.15)
    mu = preset("model-uncertainty")
    assert mu.axis_names == ("mass_scale", "inertia_scale")
    assert (min(mu.grid[0].values), max(mu.grid[0].values)) == (0.7, 1.3)
    assert (min(mu.grid[1].values), max(mu.grid[1].values)) == (0.7, 1.3)
    assert set(mu.controllers) == {"paper", "implicit-cf", "pd"}
    with pytest.raises(SpecError, match="^SPEC 'nonesuch' is neither a TOML file nor a preset"):
        load_spec("nonesuch")


def test_a_declared_but_unavailable_axis_says_why(monkeypatch):
    from twistwalk.campaign import spec as spec_mod

    monkeypatch.setitem(spec_mod.NOT_AVAILABLE_AXES, "mass_scale", "because")
    with pytest.raises(NotAvailableError) as exc:
        small(grid={"mass_scale": [0.7, 1.3]})
    assert str(exc.value) == "[grid] mass_scale: axis 'mass_scale' is not available yet: because"
    monkeypatch.undo()
    assert len(small(grid={"mass_scale": [0.7, 1.3]}).runs()) == 2


def test_pd_baseline_is_the_linear_part_of_the_paper_law():
    mu1, mu2, eps = 12.0767, 24.395, 0.1
    g = pd_gains(mu1, mu2, eps)
    assert g["kp"] == pytest.approx(mu2 / eps) and g["kd"] == pytest.approx(mu1 / eps)
    over = controller("pd").overrides({"mu1": mu1, "mu2": mu2, "N": 9.2, "boundary_layer": eps})
    assert over["boundary_layer"] == PD_LAYER
    rng = np.random.default_rng(0)
    e1, e2 = rng.uniform(-10, 10, 200), rng.uniform(-10, 10, 200)
    u = boundary_layer_law(e1, e2, *over["gains"], PD_LAYER)
    pd = -g["kp"] * e1 - g["kd"] * e2
    assert np.max(np.abs(u - pd)) <= 0.01 * np.max(np.abs(pd))
    # the failing case: the paper's own law is far from that PD at the same errors
    paper = boundary_layer_law(e1, e2, mu1, mu2, eps)
    assert np.max(np.abs(paper - pd)) > 0.5 * np.max(np.abs(pd))
    # and near the origin the paper's law has the same slope
    small_e = 1e-6
    assert boundary_layer_law(small_e, 0.0, mu1, mu2, eps) / small_e == pytest.approx(
        -g["kp"], rel=1e-4
    )


def test_store_refuses_another_spec_to_the_letter_and_never_duplicates(tmp_path):
    smoke = preset("smoke")
    store = ResultStore(tmp_path)
    store.bind_spec(smoke)
    row = {
        "run_id": "r1",
        "index": 0,
        "controller": "paper",
        "params": {"push_fx_N": 0.0},
        "status": "ok",
        "error": None,
        "metrics": {"fell": False},
        "wall_time_s": 1.0,
    }
    assert store.add(row) is True
    assert store.add({**row, "metrics": {"fell": True}}) is False
    assert store.count() == 1 and store.rows()[0]["metrics"] == {"fell": False}
    other = small()
    with pytest.raises(SpecMismatchError) as exc:
        store.bind_spec(other)
    assert str(exc.value) == (
        f"{str(tmp_path)!r} holds campaign 'smoke' with spec hash {smoke.spec_hash}, not the "
        f"given spec 't' (hash {other.spec_hash}); use the same spec to resume, another --out, "
        f"or --new to start over (the old store is kept as results.sqlite.{smoke.spec_hash})"
    )
    store.bind_spec(smoke)  # the same spec is accepted
    path = store.write_csv(smoke.axis_names)
    lines = path.read_text().splitlines()
    assert lines[0].split(",") == csv_columns(smoke.axis_names)
    assert len(lines) == 2 and "wall_time_s" not in METRIC_COLUMNS
    store.close()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["campaign"], "'twistwalk campaign' needs exactly one of SPEC or --report DIR"),
        (
            ["campaign", "smoke", "--report", "x"],
            "'twistwalk campaign' needs exactly one of SPEC or --report DIR",
        ),
        (["campaign", "smoke", "--workers", "0"], "--workers '0' must be a whole number >= 1"),
        (
            ["campaign", "friction-x"],
            "SPEC 'friction-x' is neither a TOML file nor a preset "
            "(presets: friction, initial-error, model-uncertainty, parasitic, push-map, "
            "push-map-mujoco, smoke, transfer)",
        ),
    ],
)
def test_cli_argument_errors(argv, message, capsys):
    from twistwalk.cli import main

    assert main(argv) == 1
    assert capsys.readouterr().err == f"twistwalk: error: {message}\n"


def test_cli_report_of_a_directory_without_store(tmp_path, capsys):
    from twistwalk.cli import main

    assert main(["campaign", "--report", str(tmp_path)]) == 1
    assert capsys.readouterr().err == (
        f"twistwalk: error: --report {str(tmp_path)!r} holds no campaign store (results.sqlite)\n"
    )


def test_a_walk_short_of_its_steps_without_a_fall_is_not_recovered():
    from twistwalk.campaign.report import cell_table, controller_table, recovery_boundary

    def row(fx, fell, done):
        m = {
            "fell": fell,
            "steps_completed": done,
            "steps_requested": 3,
            "all_settled_within_Td": False,
            "settling_max_s": None,
            "torque_peak_1_Nm": 1.0,
        }
        return {"controller": "c", "params": {"push_fx_N": fx}, "status": "ok", "metrics": m,
                "wall_time_s": 1.0}  # fmt: skip

    rows = [row(0.0, False, 3), row(50.0, False, 3), row(100.0, False, 2), row(150.0, False, 3)]
    bound = recovery_boundary(rows, ("push_fx_N",))["c"]
    assert bound == [{"y": None, "direction": "+", "largest_recovered": 50.0,
                      "first_failed": 100.0}]  # fmt: skip
    assert cell_table(rows, ("push_fx_N",))["c"][(100.0, None)]["fall_fraction"] == 1.0
    assert controller_table(rows)[0]["fell"] == 0
    assert controller_table(rows)[0]["not_recovered"] == 1
    rows[2] = row(100.0, False, 3)  # the failing case: with every step walked it recovered
    assert recovery_boundary(rows, ("push_fx_N",))["c"][0]["largest_recovered"] == 150.0
