import json

import pytest

from twistwalk.cli import main
from twistwalk.control import certify, settling_time_bound, tune_twisting

REQUIRED = ("mu1", "mu2", "mu1_min", "mu2_min", "binding", "bound_s", "worst_case_s")


def _json(capsys, argv):
    rc = main(argv)
    out = capsys.readouterr().out
    d = json.loads(out)
    assert rc == (0 if d["certificate"]["bound_within_target"] else 3)  # 3: not certified
    return d


def test_tune_json_paper_gains(capsys):
    beta = 73.8 / 20.7
    d = _json(
        capsys,
        [
            "tune",
            "--N",
            "19.2",
            "--r0",
            "0.05",
            "--settling-time",
            "0.5",
            "--beta",
            repr(beta),
            "--gains",
            "20.7,73.8",
            "--samples",
            "2000",
            "--json",
        ],
    )
    for key in REQUIRED + ("settling_time_s",):
        assert key in d
    assert d["mode"] == "given"
    assert (d["mu1"], d["mu2"]) == (20.7, 73.8)
    assert d["binding"][1] == "beta*mu1"
    assert d["mu2_min"] == pytest.approx(73.8, rel=1e-14)
    assert d["settling_time_s"] == 0.5
    assert d["bound_s"] == pytest.approx(settling_time_bound(20.7, 73.8, 19.2, 0.05).bound_s)
    assert d["bound_s"] > 3.0 and d["worst_case_s"] > 0.5
    assert "FAIL" in d["verdict"]
    cert = certify((20.7, 73.8), 19.2, 0.05, 0.5, samples=2000)
    assert d["certificate"]["monte_carlo_max_s"] == cert.monte_carlo.max_settling_time_s


def test_tune_table_default_rules(capsys):
    rc = main(
        [
            "tune",
            "--N",
            "19.2",
            "--r0",
            "0.05",
            "--settling-time",
            "0.5",
            "--boundary-layer",
            "0.1",
            "--samples",
            "1000",
        ]
    )
    out = capsys.readouterr().out
    assert rc in (0, 3)  # 3: the certificate does not pass
    assert "<- binds" in out
    assert "2*delta/(T_s*sqrt(1-eta^2))+N" in out and "beta*mu1" in out
    assert "rigorous bound" in out and "to layer (s)" in out
    assert "verdict:" in out


def test_tune_certified_json(capsys):
    d = _json(
        capsys,
        [
            "tune",
            "--N",
            "19.2",
            "--r0",
            "0.05",
            "--settling-time",
            "0.5",
            "--certified",
            "--boundary-layer",
            "0.1",
            "--samples",
            "2000",
            "--seed",
            "1",
            "--json",
        ],
    )
    assert d["mode"] == "certified"
    assert d["bound_s"] <= d["settling_time_s"]
    assert d["worst_case_s"] <= d["bound_s"] * (1 + 1e-12)
    assert d["layer_bound_s"] <= 0.5
    assert "PASS" in d["verdict"]
    assert d["certified_search"]["monotone_checked"] is True


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--beta", "5", "--eta", "0.5"], "--eta '0.5' violates 0 < --eta < 1/beta = 0.2"),
        (["--gains", "1,2,3"], "--gains='1,2,3' is not of the form MU1,MU2"),
        (["--gains", "20.7,abc"], "--gains MU2='abc' is not a real number"),
        (
            ["--gains", "20.7,30"],
            "--gains '20.7,30': mu2=30 violates mu2 > mu1 + N = 39.9 (finite)",
        ),
        (["--certified", "--gains", "30,70"], "--certified and --gains are mutually exclusive"),
        (["--samples", "many"], "--samples='many' is not an integer"),
        (["--boundary-layer", "-1"], "--boundary-layer '-1' must be a number > 0"),
    ],
)
def test_tune_bad_arguments(capsys, extra, message):
    rc = main(["tune", "--N", "19.2", "--r0", "0.05", "--settling-time", "0.5", *extra])
    err = capsys.readouterr().err
    assert rc == 1
    assert err == f"twistwalk: error: {message}\n"


def test_tune_bad_number(capsys):
    rc = main(["tune", "--N", "abc", "--r0", "0.05", "--settling-time", "0.5"])
    assert rc == 1
    assert capsys.readouterr().err == "twistwalk: error: --N='abc' is not a real number\n"


def test_tune_json_is_the_certificate_to_dict_plus_tuning(capsys):
    argv = ["tune", "--N", "9.243", "--r0", "0.1", "--settling-time", "0.5"]
    d = _json(capsys, [*argv, "--boundary-layer", "0.01", "--samples", "500", "--json"])
    gains = tune_twisting(9.243, 0.1, 0.5)
    cert = certify(gains, 9.243, 0.1, 0.5, eps=0.01, samples=500)
    assert d["certificate"] == cert.to_dict()
    for key, value in d.items():  # every top-level key the certificate has is its value
        if key in cert.to_dict():
            assert value == cert.to_dict()[key], key
    assert d["boundary_layer"] == 0.01
    assert d["mu2_terms"] == dict(gains.mu2_terms) and d["binding"] == list(gains.binding)
    tuning_only = set(d) - set(cert.to_dict())
    assert tuning_only == {
        "mode",
        "mu1_min",
        "mu2_min",
        "binding",
        "mu1_terms",
        "mu2_terms",
        "violations",
        "beta",
        "eta",
        "epsilon",
        "rho",
        "delta",
        "T_s_s",
        "R",
        "r1",
        "boundary_layer",
        "certificate",
        "authority",
    }


def test_tune_reports_the_authority_fit_and_the_feasible_settling_times(capsys):
    """The paper's gains (mu1 + mu2 = 36.5) do not fit the stance joints' authority."""
    argv = ["tune", "--N", "9.243", "--r0", "0.1", "--settling-time", "0.5", "--samples", "200"]
    d = _json(capsys, [*argv, "--feasible", "--json"])
    a = d["authority"]
    b = a["authority"]["per_joint_rad_s2"]
    assert a["peak_rad_s2"] == pytest.approx(d["mu1"] + d["mu2"])
    assert a["fits_per_joint"] == [a["peak_rad_s2"] <= x for x in b] == [False] * 3 + [True] * 3
    for method in ("rules", "certified"):
        f = a["smallest_settling_time"][method]
        assert f["feasible"] == [False] * 3 + [True] * 3
        assert f["none_feasible_joints"] == ["stance_ankle", "stance_knee", "stance_hip"]
        assert f["paper_settling_time_s"] is None  # no single T^d for every joint
        for j in range(3, 6):  # the gains at the T^d found fit the budget
            assert f["mu1"][j] + f["mu2"][j] <= f["budget_rad_s2"][j] * (1 + 1e-12)
    main(argv)
    text = capsys.readouterr().out
    assert "stance_ankle" in text and "does NOT fit" in text
    # the rules' smallest T^d always (instant); the certificate's only with --feasible
    assert "smallest feasible T^d (rules gains, r0 = 0.1)" in text
    assert "no single T^d can be guaranteed" in text
    assert "certified gains" not in text and "smallest feasible T^d (certified" not in text
