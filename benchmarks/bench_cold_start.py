"""Cold start: time to the first simulated step on a fresh install, next to MuJoCo's.

Each measurement is a new process with an empty user cache directory (``XDG_CACHE_HOME``
in a temporary directory, no ``NUMBA_*`` variable), so nothing compiled earlier on this
machine is used:

* **shipped kernels** -- ``twistwalk simulate --steps 1 --no-compare --no-figures``, the
  whole process (an upper bound on the time to its first step): the portable kernels in
  ``twistwalk/_kernel_cache.zip`` are unpacked and loaded;
* **warm cache** -- the same command again in the same cache directory;
* ``--compile`` -- the shipped kernels refused (``NUMBA_CPU_NAME`` set to this CPU, which
  the archive was not built for): what a machine the archive does not fit pays once;
* the peer: a new process that imports ``mujoco``, loads the same robot (MJCF from
  ``bench_sim.mjcf_from_biped``) and takes one ``mj_step``.

``--fresh-venv`` first installs this checkout into a new virtual environment
(``pip install .``, as the README says; its time is printed, not counted) and times that
install's ``twistwalk``; without it, the current interpreter's ``twistwalk`` is used.

Run: python benchmarks/bench_cold_start.py [--repeats 3] [--compile] [--fresh-venv]
(MuJoCo optional: pip install mujoco)
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 10.0
_MUJOCO_PROBE = (
    "import sys, mujoco; m = mujoco.MjModel.from_xml_path(sys.argv[1]); "
    "d = mujoco.MjData(m); mujoco.mj_step(m, d)"
)


def _clean_env(cache_home: str, **extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env.pop("PYTHONPATH", None)
    return {**env, "XDG_CACHE_HOME": cache_home, **extra}


def _timed(cmd: list[str], env: dict[str, str]) -> tuple[float, str]:
    t0 = time.perf_counter()
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    if out.returncode != 0:
        raise SystemExit(f"{' '.join(cmd[:3])} failed ({out.returncode}):\n{out.stderr[-2000:]}")
    return wall, out.stderr


def _simulate_cmd(twistwalk: str, out_dir: str) -> list[str]:
    return [twistwalk, "simulate", "--steps", "1", "--no-compare", "--no-figures", "--out", out_dir]


def _fresh_venv(tmp: str) -> str:
    venv = Path(tmp) / "venv"
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    pip = [str(venv / "bin" / "pip"), "install", "-q", str(ROOT)]
    out = subprocess.run(pip, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise SystemExit(f"pip install . failed:\n{out.stderr[-2000:]}")
    print(f"fresh venv + pip install . : {time.perf_counter() - t0:.1f} s (not counted)")
    return str(venv / "bin" / "twistwalk")


def _ours(twistwalk: str, repeats: int, compile_too: bool) -> dict[str, list[float]]:
    times: dict[str, list[float]] = {"shipped": [], "warm": [], "compile": []}
    for _ in range(repeats):
        with tempfile.TemporaryDirectory(prefix="tw-cold-") as home:
            env = _clean_env(home)
            wall, err = _timed(_simulate_cmd(twistwalk, f"{home}/run"), env)
            if "compiling kernels" in err:
                print("  note: the shipped kernels did not fit; this run compiled")
            times["shipped"].append(wall)
            times["warm"].append(_timed(_simulate_cmd(twistwalk, f"{home}/run2"), env)[0])
    if compile_too:
        import llvmlite.binding as ll

        with tempfile.TemporaryDirectory(prefix="tw-cold-") as home:
            env = _clean_env(home, NUMBA_CPU_NAME=ll.get_host_cpu_name())
            times["compile"].append(_timed(_simulate_cmd(twistwalk, f"{home}/run"), env)[0])
    return times


def _mujoco(repeats: int) -> list[float] | None:
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return None
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from bench_sim import mjcf_from_biped

    from twistwalk.model import load_biped

    with tempfile.TemporaryDirectory(prefix="mj-cold-") as tmp:
        xml = Path(tmp) / "biped.xml"
        xml.write_text(mjcf_from_biped(load_biped(), 1e-3, 0.5))
        cmd = [sys.executable, "-c", _MUJOCO_PROBE, str(xml)]
        return [_timed(cmd, _clean_env(tmp))[0] for _ in range(repeats)]


def main() -> None:
    """Print the cold-start figures next to MuJoCo's and the target."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--compile", action="store_true", help="also time a compile from scratch")
    ap.add_argument("--fresh-venv", action="store_true", help="install into a new venv first")
    args = ap.parse_args()
    print(f"machine: {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory(prefix="tw-venv-") as tmp:
        exe = (
            _fresh_venv(tmp) if args.fresh_venv else str(Path(sys.executable).parent / "twistwalk")
        )
        ours = _ours(exe, args.repeats, args.compile)
    best = min(ours["shipped"])
    print(f"twistwalk simulate --steps 1, empty cache, shipped kernels: {best:.2f} s (best of "
          f"{args.repeats}; all {', '.join(f'{t:.2f}' for t in ours['shipped'])})")  # fmt: skip
    print(f"twistwalk simulate --steps 1, warm cache:                   {min(ours['warm']):.2f} s")
    if ours["compile"]:
        print(
            f"twistwalk simulate --steps 1, compiling (no shipped fit): {ours['compile'][0]:.1f} s"
        )
    mj = _mujoco(args.repeats)
    if mj is not None:
        print(f"peer: MuJoCo new process, import + load + first mj_step: {min(mj):.2f} s; "
              f"ratio {best / min(mj):.1f}")  # fmt: skip
    verdict = "MET" if best < TARGET_S else "NOT MET"
    print(f"target: first step on a fresh install < {TARGET_S:.0f} s: {best:.2f} s ({verdict})")


if __name__ == "__main__":
    main()
