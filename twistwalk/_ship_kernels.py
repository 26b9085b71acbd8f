"""Build and check the portable kernel cache shipped in the package (a release tool).

``python -m twistwalk._ship_kernels ship``
    In a fresh temporary numba cache directory and with ``NUMBA_CPU_NAME=generic``, a
    subprocess compiles the kernels of the default scenarios (:func:`warm`); their
    cache files and a manifest (numba version, Python cache tag, machine, CPU name,
    the sha256 of every source file they were compiled from) are written to
    ``twistwalk/_kernel_cache.zip``, renamed into place when complete. Run it after
    any change to a kernel module; ``check`` (and ``tests/sim/test_kernel_cache.py``)
    says when it is due.
``python -m twistwalk._ship_kernels check``
    Exit 0 when every source file the shipped kernels were compiled from is unchanged,
    1 (listing the files) otherwise.
``python -m twistwalk._ship_kernels warm``
    Compile the kernels into the current cache directory (e.g. in a campaign image).
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import tempfile
import zipfile
from collections.abc import Sequence
from pathlib import Path, PurePosixPath

from twistwalk._numba_cache import (
    MANIFEST_NAME,
    PACKAGE_DIR,
    PORTABLE_CPU_NAME,
    SHIPPED_ARCHIVE,
    kernel_cache_subdir,
    read_manifest,
    running_environment,
    source_sha256,
)

__all__ = ["build_archive", "main", "source_of", "stale_sources", "warm"]

_USAGE = "usage: python -m twistwalk._ship_kernels {ship,check,warm}"


def warm() -> None:
    """Compile the kernels the default commands use: featured, its comparison, the paper's.

    In the own engine's compiled closed loop and in its per-step path.
    """
    import numpy as np

    from twistwalk.gaitopt import load_default_reference
    from twistwalk.model import load_biped
    from twistwalk.pipeline import ScenarioOptions, featured_options, run_scenario
    from twistwalk.sim import Simulator, solve_contact

    biped, ref = load_biped(), load_default_reference()
    for opts in (
        featured_options(steps=1),
        featured_options(steps=1, contact_feasible=False, dcm_barrier=False),
        featured_options(steps=1, dcm_barrier=False),
        ScenarioOptions(steps=1),
        ScenarioOptions(steps=1, law="implicit", contact_feasible=True),
    ):
        run_scenario(biped, ref, opts)
    saved = Simulator.compiled_loop  # the per-step path (a fall, a Python controller)
    Simulator.compiled_loop = False
    try:
        run_scenario(biped, ref, featured_options(steps=1))
    finally:
        Simulator.compiled_loop = saved
    try:  # the second engine's record kernel, when MuJoCo is installed
        import mujoco  # noqa: F401
    except ImportError:
        pass
    else:
        run_scenario(biped, ref, featured_options(steps=1, engine="mujoco"))
    W = np.array([[2.0, 0.5], [0.5, 1.0]])
    for method in ("pgs", "exact"):
        solve_contact(W, np.array([-1.0, 0.2]), 0.5, method)


def source_of(member: str) -> str:
    """Return the package source file a cache member was compiled from (``twistwalk/x/y.py``).

    numba names cache files ``<module>.<qualname>-<line>.<python tag>[.<n>].nb[ic]``.
    """
    path = PurePosixPath(member)
    return str(path.parent / (path.name.split(".", 1)[0] + ".py"))


def stale_sources(manifest: dict, package_root: Path = PACKAGE_DIR.parent) -> list[str]:
    """Return the manifest's source files whose content changed since the kernels were built."""
    stale = []
    for rel, digest in sorted(manifest.get("sources", {}).items()):
        path = package_root / rel
        if not path.is_file() or source_sha256(path) != digest:
            stale.append(rel)
    return stale


def build_archive(cache_dir: Path, archive: Path = SHIPPED_ARCHIVE) -> dict:
    """Zip the package's cache files under ``cache_dir`` with their manifest; return it."""
    base = cache_dir / kernel_cache_subdir()
    root = base / PACKAGE_DIR.name
    members = sorted(
        p.relative_to(base).as_posix() for p in root.rglob("*") if p.suffix in (".nbi", ".nbc")
    )
    if not members:
        raise FileNotFoundError(f"no numba cache files under {root}: run 'warm' first")
    sources = {s: source_sha256(PACKAGE_DIR.parent / s) for s in sorted(map(source_of, members))}
    manifest = {**running_environment(), "cpu_name": PORTABLE_CPU_NAME, "sources": sources}
    payload = json.dumps(manifest, sort_keys=True).encode()
    manifest["id"] = hashlib.sha256(payload).hexdigest()[:16]
    tmp = archive.with_name(archive.name + ".tmp")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_LZMA) as zf:
        for name in members:  # fixed timestamps: the same kernels give the same archive
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            zf.writestr(info, (base / name).read_bytes(), compress_type=zipfile.ZIP_LZMA)
        zf.writestr(
            zipfile.ZipInfo(MANIFEST_NAME, (1980, 1, 1, 0, 0, 0)),
            json.dumps(manifest, indent=1, sort_keys=True),
        )
    os.replace(tmp, archive)
    return manifest


def _ship() -> int:
    with tempfile.TemporaryDirectory(prefix="twistwalk-kernels-") as tmp:
        env = {**os.environ, "NUMBA_CACHE_DIR": tmp, "NUMBA_CPU_NAME": PORTABLE_CPU_NAME}
        env["PYTHONPATH"] = os.pathsep.join(
            filter(None, [str(PACKAGE_DIR.parent), env.get("PYTHONPATH")])
        )
        subprocess.run(
            [sys.executable, "-m", "twistwalk._ship_kernels", "warm"], env=env, check=True
        )
        manifest = build_archive(Path(tmp))
    size_kB = SHIPPED_ARCHIVE.stat().st_size / 1e3
    print(
        f"wrote {SHIPPED_ARCHIVE} ({size_kB:.0f} kB, {len(manifest['sources'])} source files,"
        f" id {manifest['id']})"
    )
    return 0


def _check() -> int:
    manifest = read_manifest()
    if manifest is None:
        print(
            f"no shipped kernels at {SHIPPED_ARCHIVE}: run 'python -m twistwalk._ship_kernels ship'"
        )
        return 1
    stale = stale_sources(manifest)
    if stale:
        print(
            "shipped kernels are stale (run 'python -m twistwalk._ship_kernels ship'): "
            + ", ".join(stale)
        )
        return 1
    print(f"shipped kernels {manifest['id']} match the sources ({len(manifest['sources'])} files)")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``ship``, ``check`` or ``warm``; return the exit code (2 on a usage error)."""
    args = list(sys.argv[1:] if argv is None else argv)
    if args == ["warm"]:
        warm()
        return 0
    if args == ["ship"]:
        return _ship()
    if args == ["check"]:
        return _check()
    print(_USAGE, file=sys.stderr)
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
