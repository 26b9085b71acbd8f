"""Gait optimisation benchmark: the whole ``twistwalk optimize`` process next to Drake's.

Run: python benchmarks/bench_gaitopt.py [--quick | --whole-only] [--repeats K] [--json FILE]
[--drake-python PY | --no-drake | --collocation-only] [--against DIR]

* **whole process**, start to file written: ``twistwalk optimize --intervals N``
  as a subprocess (``python -m twistwalk.cli``), N = 20 and 40, with a cold cache
  (a fresh ``TWISTWALK_CACHE_DIR``: model, block functions and their
  compilation built from scratch) and a warm one (median of ``--repeats``, 3 by
  default, with the spread of the warm runs), with the build/solve split the
  command reports and its CPU time;
* ``--against DIR``: the same warm whole process of another checkout (e.g. main's
  worktree), interleaved run by run with this one's, best and median of each and
  their ratio: on a shared machine the only fair before/after;
* **Drake** in the same run: ``benchmarks/drake_gait.py`` (pydrake in a separate
  venv, installed on first use; see that file for what it solves) on the same
  problem from the same initial guess (written to a file by
  :func:`export_problem`), its solution then checked with twistwalk's own J and
  g (:func:`check_drake_solution`); its IPOPT status, iterations and J are
  printed with its time — when it cannot give a figure, Drake's figures of
  issue 14 are printed, marked as such; and ``benchmarks/drake_collocation.py``:
  Drake's own ``DirectCollocation`` on the stance-foot-welded plant (dynamics in
  C++), the same problem with its path constraints at the knots only (see that
  file), with twistwalk's J and g at its solution (the midpoints' violation
  shows there); the fair peer for the 0.25x target;
* **build flat in N**: in-process build with a warm cache at 10, 20, 40, 80
  intervals, and the cold builds of the whole-process runs;
* exact Hessian against L-BFGS, ``Function.map`` "serial" against "unroll";
* an infeasible request (``--torque-limit 1``): time, IPOPT's status, the group named;
* convergence in N, robustness to 10 perturbed guesses, the gait at the defaults.

Each target of issues 14 and 21 is printed next to its figure (``--whole-only``: the
whole-process runs and the two Drake peers only). The machine is shared: the load
average is printed with the figures, and CPU times next to wall times.
"""

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from twistwalk.gaitopt import GaitOptions, GaitProblem, _compiled  # noqa: E402
from twistwalk.model import load_biped  # noqa: E402

#: Drake's whole-process figures of issue 14 (Drake 1.58, same problem, earlier run on main).
ISSUE_DRAKE_S = {
    20: {"whole_s": 6.65, "build_s": 0.19, "solve_s": 5.30},
    40: {"whole_s": 11.83, "build_s": 0.21, "solve_s": 10.39},
}


def _cpu_children() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run_optimize(
    intervals: int, cache: str, extra: tuple[str, ...] = (), repo: Path = REPO
) -> dict:
    """One whole ``twistwalk optimize`` process of the checkout ``repo``: wall, CPU, summary."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "gait.npz"
        cmd = [
            sys.executable,
            "-m",
            "twistwalk.cli",
            "optimize",
            "--intervals",
            str(intervals),
            "--out",
            str(out),
            "--json",
            "--quiet",
            *extra,
        ]
        env = {**os.environ, "PYTHONPATH": str(repo), _compiled.CACHE_ENV: cache}
        c0, t0 = _cpu_children(), time.perf_counter()
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=repo)
        wall, cpu = time.perf_counter() - t0, _cpu_children() - c0
        row = {
            "intervals": intervals,
            "wall_s": wall,
            "cpu_s": cpu,
            "rc": proc.returncode,
            "written": out.exists(),
        }
        if proc.returncode == 0:
            summary = json.loads(proc.stdout)
            row.update(
                {
                    k: summary[k]
                    for k in ("status", "iterations", "cost", "build_time_s", "solve_time_s")
                }
            )
            # the command writes the file only when verify() passes
            row["verify_passed"] = out.exists()
            row["worst_margin"] = min(summary["verify"]["margins"].values())
        else:
            row["stderr"] = proc.stderr.strip().splitlines()[-1:]
        return row


def whole_process(sizes, repeats: int) -> dict:
    out = {}
    for n in sizes:
        with tempfile.TemporaryDirectory() as cache:
            cold = run_optimize(n, cache)
            warm = [run_optimize(n, cache) for _ in range(repeats)]
        best = sorted(warm, key=lambda r: r["wall_s"])[len(warm) // 2]
        walls = [r["wall_s"] for r in warm]
        out[n] = {"cold": cold, "warm": best, "warm_walls_s": walls}
        spread = f" [warm {min(walls):.2f}-{max(walls):.2f} s over {len(walls)}]"
        for label, r in (("cold", cold), ("warm", best)):
            print(
                f"  {n:3d} intervals, {label} cache: {r['wall_s']:6.2f} s wall "
                f"({r['cpu_s']:.2f} s CPU), build {r.get('build_time_s', float('nan')):.2f} s, "
                f"solve {r.get('solve_time_s', float('nan')):.2f} s, "
                f"{r.get('iterations', '-')} it, J = {r.get('cost', float('nan')):.9f}, "
                f"verify {'ok' if r.get('verify_passed') else 'FAILED'}, "
                f"file {'written' if r['written'] else 'MISSING'}"
                + (spread if label == "warm" else "")
            )
    return out


def against(sizes, repeats: int, other: Path) -> dict:
    """Warm whole processes of this checkout and of ``other``, interleaved (same load).

    Each checkout has its own warm cache (one cold run first, not counted); the
    rounds alternate the two, so that a change of the machine's load hits both.
    Printed: best and median wall and CPU time of each, and their ratio.
    """
    out = {}
    for n in sizes:
        with tempfile.TemporaryDirectory() as mine, tempfile.TemporaryDirectory() as theirs:
            caches = {"this": (REPO, mine), "other": (other, theirs)}
            for repo, cache in caches.values():
                run_optimize(n, cache, repo=repo)
            rows = {k: [] for k in caches}
            for _ in range(repeats):
                for k, (repo, cache) in caches.items():
                    rows[k].append(run_optimize(n, cache, repo=repo))
        out[n] = {}
        for k, runs in rows.items():
            walls = sorted(r["wall_s"] for r in runs)
            cpus = sorted(r["cpu_s"] for r in runs)
            out[n][k] = {
                "best_wall_s": walls[0],
                "median_wall_s": walls[len(walls) // 2],
                "best_cpu_s": cpus[0],
                "cost": runs[0].get("cost", float("nan")),
                "iterations": runs[0].get("iterations", "-"),
                "all_ok": all(r.get("verify_passed") for r in runs),
            }
        t, o = out[n]["this"], out[n]["other"]
        for label, r in (("this checkout", t), (f"{other}", o)):
            print(
                f"  {n:3d} intervals, {label}: best {r['best_wall_s']:.2f} s wall "
                f"(median {r['median_wall_s']:.2f}), best {r['best_cpu_s']:.2f} s CPU, "
                f"{r['iterations']} it, J = {r['cost']:.9f}, "
                f"verify {'ok' if r['all_ok'] else 'FAILED'} ({repeats} runs)"
            )
        print(
            f"      this / other: {t['best_wall_s'] / o['best_wall_s']:.2f}x wall, "
            f"{t['best_cpu_s'] / o['best_cpu_s']:.2f}x CPU (best of {repeats}, interleaved)"
        )
    return out


def export_problem(biped, intervals: int, path: Path) -> None:
    """Write the gait problem's numbers and twistwalk's initial guess for drake_gait.py."""
    from twistwalk.gaitopt.initial_guess import initial_guess
    from twistwalk.gaitopt.problem import stance_limits

    o = GaitOptions(intervals=intervals)
    if o.impact_mode != "toe-held":
        raise ValueError("drake_gait.py solves the toe-held problem only")
    guess = initial_guess(biped, o)
    torque, speed = stance_limits(biped, o)
    hip = o.hip_height_min_m
    np.savez(
        path,
        intervals=intervals,
        step_time_s=o.step_time_s,
        step_length_m=o.step_length_m,
        mu=o.friction_coefficient,
        zmp_margin_m=o.zmp_margin_m,
        clearance_m=o.clearance_m,
        min_normal_force_N=o.min_normal_force_N,
        torso_max_rad=o.torso_max_rad,
        knee_margin_rad=o.knee_margin_rad,
        hip_height_min_m=np.nan if hip is None else hip,
        landing_speed_min_m_s=o.landing_speed_min_m_s,
        landing_speed_max_m_s=o.landing_speed_max_m_s,
        landing_cop_margin_m=o.landing_cop_margin_m,
        acceleration_weight=o.acceleration_weight,
        tolerance=o.tolerance,
        max_iterations=o.max_iterations,
        torque_limit_Nm=torque,
        speed_limit_rad_s=speed,
        heel_x_m=biped.heel_x_m,
        toe_x_m=biped.toe_x_m,
        sole_depth_m=biped.sole_depth_m,
        guess_q=guess.q,
        guess_v=guess.v,
        guess_a=guess.a,
    )


def check_drake_solution(biped, intervals: int, path: Path) -> dict:
    """twistwalk's own J and largest constraint violation at Drake's solution (same problem)."""
    sol = np.load(path)
    problem = GaitProblem(GaitOptions(intervals=intervals), biped)
    x = np.hstack([sol["q"], sol["v"], sol["a"]]).ravel()
    viol = GaitProblem._violations(problem._main, x)
    worst = max(viol, key=viol.get)
    return {
        "twistwalk_J": float(problem._main.cost_fn(x)),
        "twistwalk_max_violation": viol[worst],
        "twistwalk_worst_group": worst,
    }


def drake(
    sizes, python: str | None, max_iter: int | None = None, script_name: str = "drake_gait.py"
) -> dict:
    """Drake's whole process per size, from benchmarks/``script_name`` (or the issue's).

    ``drake_gait.py``: the full problem, hand-written program with Python
    AutoDiff constraints; ``drake_collocation.py``: Drake's DirectCollocation on
    the stance-fixed plant (C++ dynamics), path constraints at the knots.
    The problem file (options, limits, twistwalk's initial guess) is written
    before the process starts; Drake's solution is then checked with
    twistwalk's own cost and constraints (:func:`check_drake_solution`).
    """
    script = REPO / "benchmarks" / script_name
    biped = load_biped()
    out = {}
    for n in sizes:
        with tempfile.TemporaryDirectory() as tmp:
            problem, solution = Path(tmp) / "problem.npz", Path(tmp) / "solution.npz"
            export_problem(biped, n, problem)
            cmd = [python or sys.executable, str(script), "--intervals", str(n), "--json"]
            cmd += ["--problem", str(problem), "--out", str(solution)]
            if max_iter is not None:
                cmd += ["--max-iter", str(max_iter)]
            if python is None:
                cmd.append("--install")
            c0, t0 = _cpu_children(), time.perf_counter()
            proc = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO)
            wall, cpu = time.perf_counter() - t0, _cpu_children() - c0
            try:
                res = json.loads(proc.stdout.strip().splitlines()[-1])
            except (ValueError, IndexError):
                lines = proc.stderr.strip().splitlines() or ["no output"]
                res = {"ok": False, "note": lines[-1]}
            if res.get("ok") and solution.exists():
                res.update(check_drake_solution(biped, n, solution))
        if res.get("ok"):
            out[n] = {"source": "this run", **res, "whole_s": wall, "cpu_s": cpu}
        else:
            out[n] = {
                "source": "issue 14 (not this run)",
                **ISSUE_DRAKE_S[n],
                "note": res.get("note", ""),
            }
        d = out[n]
        nan = float("nan")
        print(
            f"  {n:3d} intervals: {d['whole_s']:6.2f} s whole process "
            f"({d.get('cpu_s', nan):.2f} s CPU; import {d.get('import_s', nan):.2f} s, "
            f"build {d.get('build_s', nan):.2f} s, solve {d.get('solve_s', nan):.2f} s) "
            f"[{d['source']}]"
        )
        if d["source"] == "this run":
            if d.get("method"):
                print(f"      {d['method']}; J: Drake's trapezoid of (1/L) u'u at the knots")
            if d.get("dropped"):
                print(
                    f"      REDUCED problem (dropped: {d['dropped']}): a LOWER BOUND of "
                    f"Drake's time for the full problem"
                )
            print(
                f"      drake {d['drake']}, IPOPT {d['hessian']} Hessian, {d['linear_solver']}, "
                f"{d['status']} ({'converged' if d['success'] else 'NOT converged'}), "
                f"{d['iterations']} it (limit {d['max_iter']}), J = {d['cost']:.6f}; "
                f"twistwalk's g at Drake's x: J = {d['twistwalk_J']:.6f}, max violation "
                f"{d['twistwalk_max_violation']:.1e} ({d['twistwalk_worst_group']})"
            )
        if d.get("note"):
            print(f"      {d['note']}")
    return out


def build_flat(biped, sizes) -> dict:
    """In-process build times with a warm cache (the compiled point is shared by every N)."""
    GaitProblem(GaitOptions(intervals=sizes[0]), biped)  # fill the cache
    out = {}
    for n in sizes:
        times = [GaitProblem(GaitOptions(intervals=n), biped).build_time_s for _ in range(3)]
        out[n] = statistics.median(times)
        print(f"  {n:3d} intervals: build {out[n]:.3f} s (warm cache, median of 3)")
    return out


def hessians(biped, sizes) -> dict:
    out = {}
    for n in sizes:
        for hess in ("exact", "limited-memory"):
            p = GaitProblem(GaitOptions(intervals=n), biped, hessian=hess)
            r = p.solve(check=False).report
            out[f"{hess}_{n}"] = {
                "solve_s": r.solve_time_s,
                "iterations": r.iterations,
                "cost": r.cost,
                "status": r.status,
            }
            print(
                f"  {n:3d} intervals, {hess:14s}: solve {r.solve_time_s:5.2f} s, "
                f"{r.iterations:3d} it, J = {r.cost:.6f}, {r.status}"
            )
    return out


def map_modes(biped, n: int) -> dict:
    out = {}
    for mode in ("serial", "unroll"):
        _compiled.MAP_MODE = mode
        try:
            p = GaitProblem(GaitOptions(intervals=n), biped)
            r = p.solve(check=False).report
        finally:
            _compiled.MAP_MODE = "serial"
        out[mode] = {"build_s": p.build_time_s, "solve_s": r.solve_time_s, "cost": r.cost}
        print(
            f"  map '{mode}', {n} intervals: build {p.build_time_s:.3f} s, "
            f"solve {r.solve_time_s:.2f} s, J = {r.cost:.10f}"
        )
    return out


def infeasible() -> dict:
    with tempfile.TemporaryDirectory() as cache:
        run_optimize(20, cache)  # warm the cache for the default options
        c0, t0 = _cpu_children(), time.perf_counter()
        cmd = [
            sys.executable,
            "-m",
            "twistwalk.cli",
            "optimize",
            "--torque-limit",
            "1",
            "--out",
            str(Path(cache) / "x.npz"),
            "--quiet",
        ]
        env = {**os.environ, "PYTHONPATH": str(REPO), _compiled.CACHE_ENV: cache}
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=REPO)
        wall, cpu = time.perf_counter() - t0, _cpu_children() - c0
    message = (proc.stderr.strip().splitlines() or [""])[-1]
    print(f"  --torque-limit 1: rc {proc.returncode} after {wall:.2f} s wall ({cpu:.2f} s CPU)")
    print(f"  {message}")
    return {"wall_s": wall, "cpu_s": cpu, "rc": proc.returncode, "message": message}


def studies(biped, out: dict) -> None:
    print("\nconvergence study (default options, default guess)")
    print("intervals  cost (N^2 m s)  change on doubling  max |swing ankle speed| (rad/s)")
    previous, refs = None, {}
    out["convergence"] = []
    for n in (10, 20, 40, 80):
        ref = refs[n] = GaitProblem(GaitOptions(intervals=n), biped).solve(check=False)
        change = "" if previous is None else f"{100 * (ref.report.cost / previous - 1):+.3f} %"
        vmax = float(np.max(np.abs(ref.v[:, 5])))
        out["convergence"].append(
            {"intervals": n, "cost": ref.report.cost, "status": ref.report.status, "vmax": vmax}
        )
        print(f"{n:9d}  {ref.report.cost:14.4f}  {change:>18s}  {vmax:.2f}")
        previous = ref.report.cost
    print("\nrobustness: 10 perturbed initial guesses (20 intervals)")
    problem = GaitProblem(GaitOptions(), biped)
    guess = problem.default_guess()
    results = []
    for seed in range(10):
        r = problem.solve(guess.perturbed(seed), check=False).report
        results.append((seed, r.status, r.iterations, r.cost))
        print(f"  seed {seed}: {r.status}, {r.iterations} it, J = {r.cost:.6f}")
    best = min(c for _, s, _, c in results if s == "Solve_Succeeded")
    same = sum(1 for _, s, _, c in results if s == "Solve_Succeeded" and abs(c / best - 1) < 1e-4)
    out["robustness"] = {"runs": results, "best_cost": best, "reach_best": same}
    print(f"  {same} of 10 reach the best cost {best:.6f} within 1e-4")
    out["gait"] = refs[20].describe(biped)
    print("\ngait (20 intervals):")
    for key, value in out["gait"].items():
        print(f"  {key:28s} {value:.4f}")


def targets(out: dict) -> list[tuple[str, str, bool]]:
    """(target, figure, met) of issues 14 and 21 from the measured figures (a pure function)."""
    wp, dr, bf = out["whole_process"], out["drake"], out.get("build_flat", {})
    rows = []
    for n, limit in ((20, None), (40, 0.2)):  # issue 21: the optimize start-up
        if n not in wp:
            continue
        w = wp[n]["warm"]
        walls = wp[n]["warm_walls_s"]
        figure = (
            f"{w['wall_s']:.2f} s wall ({w['cpu_s']:.2f} s CPU; warm runs "
            f"{min(walls):.2f}-{max(walls):.2f} s)"
        )
        if limit is None:
            rows.append(("<= 1.5 s at 20 intervals, warm (issue 21)", figure, w["wall_s"] <= 1.5))
            continue
        for label, peers in (("Drake", dr), ("Drake DirectCollocation", out.get("drake_dc", {}))):
            d = peers.get(n)
            if d is None or d.get("source") != "this run":
                continue
            ratio = w["wall_s"] / d["whole_s"]
            rows.append(
                (
                    f"<= 0.2x {label}'s whole process at {n} intervals, same run (issue 21)",
                    f"{ratio:.2f}x ({figure} vs {d['whole_s']:.2f} s, {d['status']})",
                    ratio <= limit,
                )
            )
    if 40 in wp and 40 in dr:
        d = dr[40]
        ratio = wp[40]["warm"]["wall_s"] / d["whole_s"]
        drake = f"{d['whole_s']:.2f} s"
        if "cpu_s" in d:
            drake += f" ({d['cpu_s']:.2f} s CPU)"
        drake += f"; Drake: {d['source']}"
        if "status" in d:
            drake += f", {d['status']}, J = {d['cost']:.4f}"
        rows.append(
            (
                "<= 0.25x Drake's whole process at 40 intervals",
                f"{ratio:.2f}x ({wp[40]['warm']['wall_s']:.2f} s wall, "
                f"{wp[40]['warm']['cpu_s']:.2f} s CPU, vs {drake})",
                ratio <= 0.25,
            )
        )
    dc = out.get("drake_dc", {})
    if 40 in wp and dc.get(40, {}).get("source") == "this run":
        d = dc[40]
        ratio = wp[40]["warm"]["wall_s"] / d["whole_s"]
        rows.append(
            (
                "<= 0.25x Drake's whole process at 40 intervals, vs Drake DirectCollocation "
                "(C++ dynamics; path constraints at the knots only)",
                f"{ratio:.2f}x ({wp[40]['warm']['wall_s']:.2f} s wall vs {d['whole_s']:.2f} s "
                f"({d['cpu_s']:.2f} s CPU), {d['status']}, J = {d['cost']:.4f})",
                ratio <= 0.25,
            )
        )
    if 20 in wp:
        w, c = wp[20]["warm"], wp[20]["cold"]
        rows.append(
            (
                "< 2 s at 20 intervals, warm cache",
                f"{w['wall_s']:.2f} s wall ({w['cpu_s']:.2f} s CPU)",
                w["wall_s"] < 2.0,
            )
        )
        rows.append(
            (
                "< 5 s at 20 intervals, cold cache",
                f"{c['wall_s']:.2f} s wall ({c['cpu_s']:.2f} s CPU)",
                c["wall_s"] < 5.0,
            )
        )
    ns = sorted(bf)
    if ns:
        ratio = bf[ns[-1]] / bf[ns[0]]
        rows.append(
            (
                f"build flat in N ({ns[0]} -> {ns[-1]} intervals, warm)",
                f"{bf[ns[0]]:.3f} -> {bf[ns[-1]]:.3f} s ({ratio:.2f}x for {ns[-1] // ns[0]}x N)",
                ratio < 2.0,
            )
        )
    if 20 in wp and 40 in wp:
        b20, b40 = wp[20]["cold"].get("build_time_s"), wp[40]["cold"].get("build_time_s")
        if b20 and b40:
            rows.append(
                (
                    "build flat in N (cold: model, blocks, gcc)",
                    f"20: {b20:.2f} s, 40: {b40:.2f} s",
                    b40 < 1.5 * b20,
                )
            )
    return rows


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true", help="1 warm repeat, no studies")
    parser.add_argument(
        "--whole-only",
        action="store_true",
        help="only the whole-process runs and the Drake peers (and their targets)",
    )
    parser.add_argument(
        "--repeats", type=int, default=None, help="warm runs per size (default 3; --quick 1)"
    )
    parser.add_argument("--json", default=None, help="write the results to this file")
    parser.add_argument(
        "--drake-python",
        default=None,
        help="python with pydrake (default: drake_gait.py finds or installs it)",
    )
    parser.add_argument("--no-drake", action="store_true", help="use issue 14's Drake figures")
    parser.add_argument(
        "--against",
        default=None,
        metavar="DIR",
        help="also time another checkout's whole process, interleaved with this one's "
        "(e.g. main's worktree: the same load for both)",
    )
    parser.add_argument(
        "--collocation-only",
        action="store_true",
        help="of the Drake peers, only DirectCollocation (drake_gait.py stops at its "
        "iteration limit after minutes)",
    )
    args = parser.parse_args()
    out = {
        "machine": {
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            "load_average_start": os.getloadavg(),
            "python": platform.python_version(),
            "compiler": _compiled.compiler(),
            "flags": list(_compiled.COMPILE_FLAGS),
        },
    }
    print(
        f"machine: {out['machine']['platform']}, {os.cpu_count()} CPUs, load average "
        f"{os.getloadavg()[0]:.1f}; compiler {_compiled.compiler()} {_compiled.COMPILE_FLAGS}"
    )
    sizes = (20, 40)
    print("\nwhole `twistwalk optimize` process (start to file written)")
    repeats = args.repeats or (1 if args.quick else 3)
    out["whole_process"] = whole_process(sizes, repeats)
    if args.against:
        print(f"\nwarm whole process against {args.against}, interleaved")
        out["against"] = against(sizes, max(repeats, 3), Path(args.against).resolve())
    if args.no_drake:
        out["drake"] = {n: {"source": "issue 14 (not this run)", **ISSUE_DRAKE_S[n]} for n in sizes}
    elif args.collocation_only:
        out["drake"] = {}
    else:
        print(
            "\nDrake (Hermite-Simpson MathematicalProgram, plant in AutoDiff) + IPOPT, "
            "whole process"
        )
        out["drake"] = drake(sizes, args.drake_python)
    print(
        "\nDrake DirectCollocation, stance foot welded (C++ dynamics) + IPOPT, whole process;"
        "\n  same problem, path constraints (reaction, ZMP, clearance) at the N+1 knots only"
    )
    if not args.no_drake:
        out["drake_dc"] = drake(sizes, args.drake_python, script_name="drake_collocation.py")
    if not args.whole_only:
        biped = load_biped()
        print("\nbuild time against the number of intervals")
        out["build_flat"] = build_flat(biped, (10, 20, 40, 80))
        print("\nexact Hessian against limited-memory (L-BFGS)")
        out["hessian"] = hessians(biped, sizes)
        print("\nFunction.map mode")
        out["map_mode"] = map_modes(biped, 40)
        print("\ninfeasible request (warm cache)")
        out["infeasible"] = infeasible()
        if not args.quick:
            studies(biped, out)
    out["load_average_end"] = os.getloadavg()
    print(f"\nload average at the end {out['load_average_end'][0]:.1f}")
    print("\ntargets (issues 14 and 21)")
    out["targets"] = []
    for target, figure, met in targets(out):
        out["targets"].append({"target": target, "figure": figure, "met": met})
        print(f"  [{'met' if met else 'NOT met'}] {target}: {figure}")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2, default=float))


if __name__ == "__main__":
    main()
