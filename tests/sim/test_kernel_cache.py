"""The portable kernels shipped in the package (twistwalk/_kernel_cache.zip).

Unpacking is checked on constructed archives; the shipped archive is checked against the
sources it was built from; a fresh cache directory is checked to run the default scenarios
from the shipped kernels with zero numba cache misses (no compile).
"""

import ast
import json
import os
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import twistwalk._numba_cache as nc
import twistwalk._ship_kernels as ship

ROOT = Path(__file__).resolve().parents[2]
_KERNEL = re.compile(r"jit\([^)]*cache=True")  # a module holding cached numba kernels


def _archive(path, manifest, members):
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr(nc.MANIFEST_NAME, json.dumps(manifest))
        for name, data in members.items():
            zf.writestr(name, data)
    return path


def _matching_manifest(**changes):
    return {**nc.running_environment(), "id": "abc", "sources": {}, **changes}


def test_archive_is_unpacked_once_and_only_its_cache_files(tmp_path):
    members = {
        "twistwalk/sim/_kernels/stages.step-89.py311.nbi": b"index",
        "twistwalk/sim/_kernels/stages.step-89.py311.1.nbc": b"data",
        "twistwalk/sim/notes.txt": b"not a cache file",
        "../outside.nbi": b"escapes",
    }
    archive = _archive(tmp_path / "k.zip", _matching_manifest(), members)
    user = tmp_path / "user"
    user.mkdir()
    assert nc.install_shipped_cache(user, archive) == 2
    user = user / nc.kernel_cache_subdir()  # under the digest of the kernel sources
    assert (user / "twistwalk/sim/_kernels/stages.step-89.py311.nbi").read_bytes() == b"index"
    assert not (user / "twistwalk/sim/notes.txt").exists()
    assert not (tmp_path / "outside.nbi").exists()
    assert (user / ".shipped-abc").exists()
    (user / "twistwalk/sim/_kernels/stages.step-89.py311.nbi").write_bytes(b"numba rewrote it")
    assert nc.install_shipped_cache(user.parent, archive) == 0  # once per archive id
    assert (user / "twistwalk/sim/_kernels/stages.step-89.py311.nbi").read_bytes() == (
        b"numba rewrote it"
    )
    newer = _archive(tmp_path / "k2.zip", _matching_manifest(id="def"), members)
    assert nc.install_shipped_cache(user.parent, newer) == 2  # a new archive replaces its files


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("numba", "0.0.1"),
        ("python_cache_tag", "cpython-29"),
        ("machine", "z80"),
        ("cpu_name", "skylake"),
    ],
)
def test_archive_for_another_environment_is_not_unpacked(tmp_path, field, value):
    manifest = _matching_manifest(**{field: value})
    archive = _archive(tmp_path / "k.zip", manifest, {"twistwalk/a.f-1.py311.nbi": b"x"})
    assert nc.manifest_mismatch(manifest, nc.running_environment()) == [
        f"{field}: {value} != {nc.running_environment()[field]}"
    ]
    assert nc.install_shipped_cache(tmp_path, archive) == 0
    assert not (tmp_path / nc.kernel_cache_subdir()).exists()


def test_no_archive_or_a_broken_one_unpacks_nothing(tmp_path):
    assert nc.install_shipped_cache(tmp_path, tmp_path / "missing.zip") == 0
    (tmp_path / "broken.zip").write_bytes(b"not a zip")
    assert nc.install_shipped_cache(tmp_path, tmp_path / "broken.zip") == 0
    assert nc.read_manifest(tmp_path / "broken.zip") is None


def test_cache_member_names_map_to_their_source_files():
    assert ship.source_of("twistwalk/sim/_kernels/stages.step-89.py311.1.nbc") == (
        "twistwalk/sim/_kernels/stages.py"
    )
    assert ship.source_of("twistwalk/model/feet.point_in_world-42.py311.nbi") == (
        "twistwalk/model/feet.py"
    )


def test_stale_sources_names_a_changed_file(tmp_path):
    src = tmp_path / "twistwalk" / "k.py"
    src.parent.mkdir()
    src.write_text("x = 1\n")
    manifest = {"sources": {"twistwalk/k.py": nc.source_sha256(src)}}
    assert ship.stale_sources(manifest, tmp_path) == []
    src.write_text("x = 2\n")
    assert ship.stale_sources(manifest, tmp_path) == ["twistwalk/k.py"]
    src.unlink()
    assert ship.stale_sources(manifest, tmp_path) == ["twistwalk/k.py"]


def test_shipped_kernels_are_built_from_the_current_sources():
    """Fails after a kernel change until `python -m twistwalk._ship_kernels ship` is run."""
    manifest = nc.read_manifest()
    assert manifest is not None, "no twistwalk/_kernel_cache.zip: run the ship command"
    assert manifest["cpu_name"] == nc.PORTABLE_CPU_NAME
    assert ship.stale_sources(manifest) == []
    assert manifest["kernel_digest"] == nc.kernel_sources_digest()
    cached_modules = {
        p.relative_to(ROOT).as_posix()
        for p in (ROOT / "twistwalk").rglob("*.py")
        if _KERNEL.search(p.read_text())
    }
    assert cached_modules <= set(manifest["sources"])


def _twistwalk_imports(path: Path) -> set[str]:
    """The package files (relative to twistwalk/) that ``path`` imports from twistwalk."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("twistwalk"):
            base = ROOT / node.module.replace(".", "/")
            names = [base.with_suffix(".py"), base / "__init__.py"]
            names += [base / f"{a.name}.py" for a in node.names]
            out |= {p.relative_to(ROOT / "twistwalk").as_posix() for p in names if p.is_file()}
    return out


def test_kernel_sources_hold_every_kernel_module_and_what_it_imports():
    pkg = ROOT / "twistwalk"
    todo = [
        p.relative_to(pkg).as_posix() for p in pkg.rglob("*.py") if _KERNEL.search(p.read_text())
    ]
    seen: set[str] = set()
    while todo:
        rel = todo.pop()
        if rel not in seen:
            seen.add(rel)
            todo += sorted(_twistwalk_imports(pkg / rel))
    assert seen <= set(nc.KERNEL_SOURCES), sorted(seen - set(nc.KERNEL_SOURCES))


def test_the_kernel_digest_changes_with_any_kernel_source(tmp_path):
    for rel in nc.KERNEL_SOURCES:
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("x = 1\n")
    before = nc.kernel_sources_digest(tmp_path)
    assert nc.kernel_sources_digest(tmp_path) == before
    for rel in ("control/_kernels/walking.py", "model/conventions.py"):  # not the caller's file
        (tmp_path / rel).write_text("x = 2\n")
        after = nc.kernel_sources_digest(tmp_path)
        assert after != before
        before = after


_PROBE = """
import json, twistwalk
from twistwalk._ship_kernels import warm
warm()
from numba.core.registry import CPUDispatcher
import gc
ds = [o for o in gc.get_objects() if isinstance(o, CPUDispatcher)
      and getattr(o.py_func, "__module__", "").startswith("twistwalk")]
print(json.dumps({"hits": sum(sum(d.stats.cache_hits.values()) for d in ds),
                  "misses": sum(sum(d.stats.cache_misses.values()) for d in ds)}))
"""


def test_a_fresh_cache_runs_the_default_scenarios_without_compiling(tmp_path):
    manifest = nc.read_manifest()
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env.update(XDG_CACHE_HOME=str(tmp_path), PYTHONPATH=str(ROOT))
    mismatch = nc.manifest_mismatch(
        manifest or {}, {**nc.running_environment(), "cpu_name": "generic"}
    )
    if mismatch:
        pytest.skip(f"shipped kernels are for another environment ({'; '.join(mismatch)})")
    out = subprocess.run(
        [sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, timeout=600
    )
    assert out.returncode == 0, out.stderr
    stats = json.loads(out.stdout.strip().splitlines()[-1])
    assert stats["misses"] == 0 and stats["hits"] > 0, stats
    assert "compiling kernels" not in out.stderr
    kernels = tmp_path / "twistwalk" / "numba" / nc.kernel_cache_subdir()
    assert (kernels / f".shipped-{manifest['id']}").exists()
