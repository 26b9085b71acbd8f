"""The default gait problem: solved, verified independently with Pinocchio from the saved file."""

import numpy as np
import pytest

from twistwalk.gaitopt import load_default_reference
from twistwalk.model import impact_map, relabel

T = 0.53
L = 0.265


def _points(biped, ref):
    return [biped.stance_kinematics(q, v) for q, v in zip(ref.q, ref.v, strict=True)]


def test_default_problem_solves_and_verifies(solved, verification):
    assert solved.report.status == "Solve_Succeeded"
    assert solved.report.success
    res, mar = verification.residuals, verification.margins
    assert res["inverse_dynamics_torque_Nm"] < 1e-6
    assert min(mar.values()) >= -1e-8, verification.worst_margin
    assert verification.periodicity_error < 1e-8
    assert res["collocation_defect"] < 1e-8
    assert res["stance_reaction_N"] < 1e-6
    assert verification.passed()
    # every group of the spec is in the report
    for key in (
        "normal_force_N",
        "friction_N",
        "zmp_heel_m",
        "zmp_toe_m",
        "clearance_m",
        "torque_limit_Nm",
        "speed_limit_rad_s",
        "torso_rad",
        "stance_knee_rad",
        "swing_knee_rad",
        "landing_speed_min_m_s",
        "landing_speed_max_m_s",
        "impact_landing_normal_impulse",
        "impact_landing_friction",
        "impact_landing_cop_heel",
        "impact_landing_cop_toe",
        "impact_toe_normal_impulse",
        "impact_toe_friction",
        "impact_old_heel_rises",
    ):
        assert key in mar


def test_swing_foot_lands_flat_translating_in_the_band_with_a_real_impact(saved, biped):
    kin = biped.stance_kinematics(saved.q[-1], saved.v[-1])
    for corner in ("swing_heel", "swing_toe"):
        assert abs(kin[corner].position_m[1]) < 1e-9
        assert 0.1 - 1e-9 <= -kin[corner].velocity_m_s[1] <= 0.3 + 1e-9
    assert abs(kin["swing_ankle"].position_m[0] - L) < 1e-9
    assert abs(np.sum(saved.q[-1])) < 1e-9  # foot pitch
    assert abs(np.sum(saved.v[-1])) < 1e-9  # foot pitch rate
    imp = impact_map(biped, saved.q[-1], saved.v[-1], "left", "toe-held", 0.5)
    assert imp.landing_impulse_Ns[1] > 1.0  # clearly > 0: a real impact
    assert np.max(np.abs(imp.v_new - relabel(saved.v[-1]))) > 1.0  # a velocity jump
    # toe-held impact conditions
    assert imp.admissible, imp.margins
    assert imp.toe_impulse_Ns[1] >= 0
    assert abs(imp.toe_impulse_Ns[0]) <= 0.5 * imp.toe_impulse_Ns[1] + 1e-12
    assert abs(imp.landing_impulse_Ns[0]) <= 0.5 * imp.landing_impulse_Ns[1]
    assert biped.heel_x_m <= imp.landing_cop_x_m <= biped.toe_x_m
    assert imp.old_heel_vz_m_s > 0
    # periodicity with the independent impact map
    np.testing.assert_allclose(saved.q[0], relabel(saved.q[-1]), atol=1e-8)
    np.testing.assert_allclose(saved.v[0], imp.v_new, atol=1e-8)


def test_stance_reaction_clearance_posture_and_limits_hold(saved, biped):
    tol = 1e-8
    for i in range(len(saved.t_s)):
        q, v, a = saved.q[i], saved.v[i], saved.a[i]
        r = biped.stance_reaction(q, v, a)
        assert r.force_z_N >= 10.0 - tol
        assert abs(r.force_x_N) <= 0.5 * r.force_z_N + tol
        assert biped.heel_x_m + 0.01 - tol <= r.zmp_x_m <= biped.toe_x_m - 0.01 + tol
        kin = biped.stance_kinematics(q)
        env = 0.03 * np.sin(np.pi * saved.t_s[i] / T) ** 2
        assert kin["swing_heel"].position_m[1] >= env - tol
        assert kin["swing_toe"].position_m[1] >= env - tol
        assert abs(q[0] + q[1] + q[2]) <= 0.2 + tol  # torso
        assert q[1] <= tol and q[4] >= -tol  # knees bend the human way, never hyper-extend
        tau = biped.stance_inverse_dynamics(q, v, a)
        np.testing.assert_allclose(tau, saved.tau[i], rtol=0, atol=1e-6)
        assert np.all(np.abs(tau) <= 150.0 + tol)
        assert np.all(np.abs(v) <= 12.0 + tol)


def test_the_gait_is_the_natural_one_of_the_spec(saved, biped):
    """Spec section 3, 'What is known' (Drake + IPOPT, 20 intervals)."""
    g = saved.describe(biped)
    assert 0.80 <= g["hip_height_min_m"] and g["hip_height_max_m"] <= 0.86
    assert 0.10 <= g["stance_knee_flex_min_rad"] and g["stance_knee_flex_max_rad"] <= 0.62
    assert -0.16 <= g["torso_min_rad"] and g["torso_max_rad"] <= -0.02
    assert 50.0 <= g["max_abs_torque_Nm"] <= 66.0
    assert 250.0 <= g["min_normal_force_N"] <= 300.0
    assert g["landing_speed_m_s"] == pytest.approx(0.3, abs=1e-8)  # the band's upper edge
    assert 3.0 <= g["landing_impulse_Ns"] <= 3.6
    assert 0.0 <= g["toe_impulse_Ns"] <= 0.01
    assert 1300.0 <= g["cost"] <= 1370.0


def test_reoptimisation_matches_the_bundled_reference(solved):
    bundled = load_default_reference()
    assert bundled.options == solved.options
    assert bundled.report.status == "Solve_Succeeded"
    assert abs(solved.cost / bundled.cost - 1.0) < 1e-5
    np.testing.assert_allclose(solved.q, bundled.q, rtol=0, atol=1e-5)
    np.testing.assert_allclose(solved.v, bundled.v, rtol=0, atol=1e-5)


def test_bundled_reference_verifies(biped):
    check = load_default_reference().verify(biped)
    assert check.passed(), (check.residuals, check.worst_margin)


def test_nine_of_ten_perturbed_starts_reach_the_same_cost(default_problem, solved):
    guess = default_problem.default_guess()
    costs = []
    for seed in range(10):
        ref = default_problem.solve(guess.perturbed(seed), check=False)
        costs.append(ref.report.cost if ref.report.success else np.inf)
    same = sum(abs(c / solved.cost - 1.0) < 1e-4 for c in costs)
    assert same >= 9, costs


def test_progress_callback_sees_every_iteration(default_problem):
    calls = []
    ref = default_problem.solve(progress=lambda *args: calls.append(args))
    assert [c[0] for c in calls] == list(range(ref.report.iterations + 1))
    assert calls[-1][1] == pytest.approx(ref.report.objective, rel=1e-9)
    assert calls[-1][2] < 1e-8
    assert calls[0][2] > 1.0  # the default guess is not feasible


def test_without_the_acceleration_term_the_objective_is_the_sthenic_cost(biped, solved):
    from twistwalk.gaitopt import GaitOptions, GaitProblem

    ref = GaitProblem(GaitOptions(intervals=10, acceleration_weight=0.0), biped).solve()
    assert ref.report.objective == pytest.approx(ref.report.cost, rel=1e-12)
    assert solved.report.objective > solved.report.cost
    assert solved.report.cost == pytest.approx(solved.cost, rel=1e-12)


def _rows_per_group_count(groups, ng):
    """How many groups claim each row of g."""
    count = np.zeros(ng, dtype=int)
    for g in groups:
        count[g.rows] += 1
    return count


_DEFAULT_ORDER = [
    "dynamics (collocation)",
    "torque limits",
    "normal force",
    "friction",
    "ZMP",
    "clearance",
    "posture (torso)",
    "landing (foot placement)",
    "landing speed band",
    "periodicity",
    "impact (landing impulse)",
    "impact (toe impulse)",
    "impact (old heel rises)",
]


@pytest.mark.parametrize("elastic", [False, True])
@pytest.mark.parametrize(
    "kw", [{}, {"impact_mode": "released", "hip_height_min_m": 0.8}], ids=["toe-held", "released"]
)
def test_the_named_groups_cover_every_constraint_row_exactly_once(biped, elastic, kw):
    from twistwalk.gaitopt import GaitOptions
    from twistwalk.gaitopt.problem import _GROUP_UNITS, _HARD_GROUPS, _Formulation

    form = _Formulation(GaitOptions(intervals=3, **kw), biped, elastic)
    functions, _ = form.load_functions({})
    form.elastic_nlp(functions) if elastic else form.nlp_functions(functions)
    assert form.ng == form.fns["g"].size1_out(0) == len(form.lbg) == len(form.ubg)
    np.testing.assert_array_equal(_rows_per_group_count(form.groups, form.ng), 1)
    names = list(dict.fromkeys(g.name for g in form.groups))
    assert set(names) <= set(_GROUP_UNITS) | set(_HARD_GROUPS)
    if elastic:  # the slacks: one per softened row, all after the gait variables
        assert form.nx == form.nx_gait + sum(k for _, k, _ in form.slack_groups)
        assert {n for n, _, _ in form.slack_groups} == set(names) - set(_HARD_GROUPS)
    else:
        assert form.nx == form.nx_gait
    if not kw and not elastic:  # the order of the rows is part of IPOPT's path
        assert names == _DEFAULT_ORDER
    if kw:
        assert "posture (hip height)" in names and "impact (old foot rises)" in names
        assert "impact (toe impulse)" not in names
    # the check can fail: a row left out, or claimed twice
    assert np.any(_rows_per_group_count(form.groups[1:], form.ng) == 0)
    assert np.any(_rows_per_group_count(form.groups + form.groups[-1:], form.ng) == 2)


def test_bounds_of_the_wrong_size_are_rejected_naming_the_group():
    from twistwalk.errors import ShapeError
    from twistwalk.gaitopt.problem import _Rows

    with pytest.raises(ShapeError) as err:
        _Rows("clearance", np.arange(3), np.zeros(2), np.zeros(3), 0.01)
    assert str(err.value) == (
        "constraint group 'clearance': bounds of shapes (2,) and (3,) for 3 rows; "
        "give scalars or one bound per row"
    )


def test_the_report_gives_the_violation_of_every_group_in_row_order(default_problem, solved):
    names = list(dict.fromkeys(g.name for g in default_problem._main.groups))
    assert list(solved.report.violations) == names
    assert max(solved.report.violations.values()) < 1e-8


def test_an_infeasible_request_names_one_of_the_problems_groups(biped):
    from twistwalk.errors import InfeasibleGaitError
    from twistwalk.gaitopt import GaitOptions, GaitProblem

    problem = GaitProblem(GaitOptions(intervals=6, torque_limit_Nm=1.0, max_iterations=30), biped)
    with pytest.raises(InfeasibleGaitError) as err:
        problem.solve()
    assert err.value.violated == "torque limits"
    assert err.value.violated in {g.name for g in problem._main.groups}
    assert "likely violated constraint group: torque limits (the closest feasible" in str(err.value)
    assert err.value.status == "Maximum_Iterations_Exceeded"
    # the same problem with a reachable limit is not diagnosed
    ref = GaitProblem(GaitOptions(intervals=6), biped).solve()
    assert ref.report.success


def test_a_feasible_problem_stopped_at_its_iteration_limit_is_not_diagnosed(biped):
    """The elastic problem of a feasible request names no group, whatever the start's last bits.

    With one monotone-barrier solve the answer depended on them (issue 21): from the
    default guess of main's scipy IK 'none', from the CasADi IK's (1e-15 away) torque
    limits by 2250 N m, from starts 1e-15 off it a negligible toe impulse or 'none'.
    """
    from twistwalk.gaitopt import GaitOptions, GaitProblem, initial_guess

    problem = GaitProblem(GaitOptions(max_iterations=3), biped)
    g = initial_guess(biped, problem.options.replace(intervals=10))
    x = np.hstack([g.q, g.v, g.a]).ravel()
    noise = np.random.default_rng(2).uniform(-1e-15, 1e-15, x.shape)
    for start in (None, x + noise):
        group, detail = problem.diagnose(start)
        assert group == "none", detail


# --------------------------------------------------------------------------- block functions
def _random_point(form, seed=0):
    return np.random.default_rng(seed).normal(scale=0.3, size=form.nx)


def _nlp_values(form, x, lam_g):
    """f, g, ∇f, ∂g/∂x and the Hessian of the Lagrangian at x (dense arrays)."""
    fns = form.fns
    return {
        "f": float(fns["f"](x)),
        "g": np.asarray(fns["g"](x)).ravel(),
        "grad_f": np.asarray(fns["grad_f"](x, [])[1]).ravel(),
        "jac_g": np.asarray(fns["jac_g"](x, [])[1]),
        "hess": np.asarray(fns["hess_lag"](x, [], 0.7, lam_g)),
    }


def _close(a, b):
    return {k: float(np.max(np.abs(a[k] - b[k])) / max(np.max(np.abs(a[k])), 1e-300)) for k in a}


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """A fresh cache directory shared by the tests of this module that compile."""
    return tmp_path_factory.mktemp("twistwalk-cache")


def _form(biped, monkeypatch, cache, compiled=True, **kw):
    from twistwalk.gaitopt import GaitOptions
    from twistwalk.gaitopt.problem import _COMPILED_KINDS, _Formulation

    monkeypatch.setenv("TWISTWALK_CACHE_DIR", str(cache))
    form = _Formulation(GaitOptions(**kw), biped, elastic=False)
    functions, how = form.load_functions({"point": _COMPILED_KINDS} if compiled else {})
    form.nlp_functions(functions)
    return form, how


def test_the_assembled_derivatives_are_casadis_derivatives_of_f_and_g(biped, monkeypatch, cache):
    """∇f, ∂g/∂x and the Hessian, assembled from the blocks, equal CasADi's AD of the NLP."""
    import casadi as cs

    form, _ = _form(biped, monkeypatch, cache, compiled=False, intervals=3)
    X, lf = cs.MX.sym("x", form.nx), cs.MX.sym("lf")
    lg = cs.MX.sym("lg", form.ng)
    f, g = form.fns["f"](X), form.fns["g"](X)
    ad = cs.Function(
        "ad",
        [X, lf, lg],
        [cs.gradient(f, X), cs.jacobian(g, X), cs.triu(cs.hessian(lf * f + cs.dot(lg, g), X)[0])],
    )
    x = _random_point(form)
    lam = np.random.default_rng(1).normal(size=form.ng)
    mine = _nlp_values(form, x, lam)
    grad, jac, hess = (np.asarray(v) for v in ad(x, 0.7, lam))
    theirs = {**mine, "grad_f": grad.ravel(), "jac_g": jac, "hess": hess}
    assert max(_close(theirs, mine).values()) < 1e-10, _close(theirs, mine)
    # the comparison can fail: a multiplier of one row dropped from the Hessian
    lam_bad = lam.copy()
    lam_bad[form.groups[-1].rows] = 0.0
    bad = np.asarray(form.fns["hess_lag"](x, [], 0.7, lam_bad))
    assert np.max(np.abs(bad - hess)) > 1e-6


def test_compiled_and_uncompiled_functions_give_the_same_nlp(biped, monkeypatch, cache):
    from twistwalk.gaitopt._compiled import NO_COMPILER_ENV

    compiled, how = _form(biped, monkeypatch, cache, intervals=4)
    assert how in ("built+compiled", "cache")
    assert compiled.fns is not None
    monkeypatch.setenv(NO_COMPILER_ENV, "1")
    plain, how_plain = _form(biped, monkeypatch, cache, intervals=4)
    assert how_plain in ("built", "cache")
    x = _random_point(compiled)
    lam = np.random.default_rng(2).normal(size=compiled.ng)
    a, b = _nlp_values(compiled, x, lam), _nlp_values(plain, x, lam)
    assert max(_close(a, b).values()) < 1e-10, _close(a, b)
    assert np.max(np.abs(a["hess"])) > 1.0  # a real comparison, not of zeros


def _external_kinds(functions):
    return {
        (fam, k) for fam, kinds in functions.items() for k, f in kinds.items() if f.is_a("External")
    }


def test_without_a_compiler_the_pure_casadi_fallback_solves_the_same_gait(
    biped, monkeypatch, tmp_path, capsys
):
    from twistwalk.gaitopt import GaitOptions, GaitProblem, _compiled

    monkeypatch.setenv("TWISTWALK_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv(_compiled.NO_COMPILER_ENV, "1")
    monkeypatch.setattr(_compiled, "_announced", set())
    assert _compiled.compiler() is None
    options = GaitOptions(intervals=6)
    plain = GaitProblem(options, biped)
    assert plain.build_kind == "built"
    assert "no C compiler found" in capsys.readouterr().err
    assert not list(tmp_path.rglob("*.so"))
    ref_plain = plain.solve()
    monkeypatch.delenv(_compiled.NO_COMPILER_ENV)
    compiled = GaitProblem(options, biped)
    assert compiled.build_kind == "built+compiled"  # the entry without libraries is rebuilt
    ref = compiled.solve()
    assert ref.report.cost == pytest.approx(ref_plain.report.cost, rel=1e-9)
    np.testing.assert_allclose(ref.q, ref_plain.q, rtol=0, atol=1e-7)


def _replace(path, data):
    tmp = path.with_name(path.name + ".damaged")
    tmp.write_bytes(data)
    tmp.replace(path)


def test_a_corrupt_or_partial_cache_entry_is_rebuilt_not_loaded(biped, monkeypatch, tmp_path):
    import json

    from twistwalk.gaitopt._compiled import load_or_build

    monkeypatch.setenv("TWISTWALK_CACHE_DIR", str(tmp_path))
    form, how = _form(biped, monkeypatch, tmp_path, intervals=3)
    assert how == "built+compiled"
    (entry,) = {p.parent for p in tmp_path.rglob("point_hess.so")}
    manifest = json.loads((entry / "manifest.json").read_text())
    lib = entry / manifest["families"]["point"]["hess"]["file"]
    good = lib.read_bytes()
    calls = []

    def build():
        calls.append(1)
        return {"point": form._point(), "report": form._report()}

    def load():
        return load_or_build(form.key_parts("point"), build, ("point",), {"point": ("hess",)})

    assert load()[1] == "cache" and not calls
    # (damaged files are put in place by a rename, as a crashed writer without our
    # atomic writes would leave them; rewriting a loaded library in place would crash
    # this very process, which has it mapped)
    _replace(lib, good[: len(good) // 2])  # a half-written library
    assert load()[1] == "built+compiled" and len(calls) == 1
    assert lib.read_bytes() == good  # rebuilt, identical
    (entry / "manifest.json").unlink()  # a build interrupted before its manifest
    assert load()[1] == "built+compiled" and len(calls) == 2
    val = entry / manifest["families"]["point"]["val"]["file"]
    _replace(val, b"garbage")
    assert load()[1] == "built+compiled" and len(calls) == 3
    assert load()[1] == "cache" and len(calls) == 3
    assert not [p for p in entry.parent.iterdir() if p.name.startswith(".")]  # no temp left


#: Every option, one change of it (for the cache-key tests).
_CHANGES = {
    "speed_m_s": 0.6,
    "step_time_s": 0.5,
    "intervals": 7,
    "impact_mode": "released",
    "friction_coefficient": 0.6,
    "zmp_margin_m": 0.02,
    "clearance_m": 0.04,
    "min_normal_force_N": 20.0,
    "torso_max_rad": 0.3,
    "knee_margin_rad": 0.1,
    "hip_height_min_m": 0.8,
    "landing_speed_min_m_s": 0.05,
    "landing_speed_max_m_s": 0.35,
    "landing_cop_margin_m": 0.01,
    "torque_limit_Nm": 100.0,
    "speed_limit_rad_s": 10.0,
    "acceleration_weight": 2e-4,
    "tolerance": 1e-8,
    "max_iterations": 100,
}


def test_the_cache_key_changes_exactly_with_what_the_block_functions_depend_on(biped):
    """A changed option changes a block's key iff it changes the block's function."""
    import dataclasses

    from twistwalk.gaitopt import GaitOptions
    from twistwalk.gaitopt.problem import _Formulation

    assert set(_CHANGES) == {f.name for f in dataclasses.fields(GaitOptions)}
    base = _Formulation(GaitOptions(intervals=4), biped, elastic=False)
    rng = np.random.default_rng(3)
    inputs = {"point": [rng.normal(size=18), 0.3], "boundary": [rng.normal(size=36), 0.0]}
    builders = {"point": "_point", "boundary": "_boundary"}

    def values(form, block):
        out = getattr(form, builders[block])()(*inputs[block])
        return np.concatenate([np.asarray(v).ravel() for v in out])

    ref = {b: values(base, b) for b in builders}
    for name, value in _CHANGES.items():
        form = _Formulation(GaitOptions(intervals=4).replace(**{name: value}), biped, False)
        for block in builders:
            same_key = form.key_parts(block) == base.key_parts(block)
            v = values(form, block)
            same_function = v.shape == ref[block].shape and np.array_equal(v, ref[block])
            assert same_key == same_function, (name, block, same_key)
    # the model is part of every key
    other = _Formulation(GaitOptions(intervals=4), biped, False)
    other.biped = type("B", (), {"urdf_path": __file__})()
    assert other.key_parts("point") != base.key_parts("point")


def test_an_unwritable_cache_builds_in_a_private_directory(biped, monkeypatch, tmp_path, capsys):
    from twistwalk.gaitopt import _compiled

    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    monkeypatch.setattr(_compiled, "_announced", set())
    form, how = _form(biped, monkeypatch, blocker / "cache", intervals=3)
    assert how == "built+compiled"
    assert "cannot write the cache" in capsys.readouterr().err
    x = _random_point(form)
    assert np.all(np.isfinite(np.asarray(form.fns["hess_lag"](x, [], 1.0, np.ones(form.ng)))))


def test_a_failing_compiler_falls_back_to_casadis_vm(biped, monkeypatch, tmp_path, capsys):
    from twistwalk.gaitopt import _compiled

    monkeypatch.setenv("CC", "false")  # a "compiler" that always fails
    monkeypatch.setattr(_compiled, "_announced", set())
    assert _compiled.compiler().endswith("false")
    form, how = _form(biped, monkeypatch, tmp_path, intervals=3)
    assert how == "built"
    assert "failed on point_hess.c" in capsys.readouterr().err
    assert not list(tmp_path.rglob("*.so"))
    assert np.isfinite(float(form.fns["f"](_random_point(form))))


def test_blocks_and_linear_terms_of_the_wrong_shapes_are_rejected():
    import casadi as cs

    from twistwalk.errors import ShapeError
    from twistwalk.gaitopt._compiled import Family, Linear

    x, w = cs.SX.sym("x", 3), cs.SX.sym("w")
    val = cs.Function("b_val", [x, w], [x, w, w])
    Family("b", {"val": val}, np.zeros((3, 4), int), np.zeros((1, 4)))  # consistent
    with pytest.raises(ShapeError) as err:
        Family("b", {"val": val}, np.zeros((2, 4), int), np.zeros((1, 4)))
    assert str(err.value) == (
        "block 'b': index of shape (2, 4) and params of shape (1, 4) for 3 variables and "
        "1 parameters per instance"
    )
    with pytest.raises(ShapeError) as err:
        Linear(np.arange(2), np.arange(2), np.ones(1))
    assert str(err.value) == (
        "linear terms: 2 rows, 2 columns and 1 values; give one of each per entry of B"
    )
