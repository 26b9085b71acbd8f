"""Where numba caches the compiled kernels, the portable kernels shipped in the package, the notice.

Cache directory
    :func:`configure_cache_dir` (run by ``import twistwalk``, before any kernel
    module is imported) sets ``NUMBA_CACHE_DIR`` to a user cache directory,
    ``$XDG_CACHE_HOME/twistwalk/numba`` (default ``~/.cache/twistwalk/numba``),
    unless the variable is already set: from a wheel install the package's
    ``__pycache__`` may not be writable. It does not import numba (``twistwalk
    optimize`` and the other commands without kernels never load it): the
    locator and the shipped kernels below are set up by :func:`_numba_imported`,
    run right after numba's ``numba.core.caching`` module is executed (a
    ``sys.meta_path`` hook, :class:`_NumbaImportHook`), that is before any
    ``cache=True`` kernel is decorated or any cache index is read; at once when
    numba was imported before twistwalk.
Install-independent cache files, keyed by every kernel source
    numba names a function's cache sub-directory after the absolute path of its
    source directory, so each install (each venv) would compile anew. Our
    locator (:class:`PackageLocator`, first in numba's list for the files of this
    package) uses the path inside the package instead, under a directory named
    after the hash of every kernel source and of the modules they import
    (:data:`KERNEL_SOURCES`, ``kernels-<digest>/twistwalk/sim/_kernels``): numba
    checks only the hash of a function's own file, so a kernel that inlines a
    function of another file would otherwise keep running that file's old code
    after it changed. numba's own checks still apply (the source file's content
    hash from numba 0.61 on, numba's version, the CPU).
Portable kernels
    Unless ``NUMBA_CPU_NAME`` is set (or numba was imported before twistwalk), the
    kernels are compiled for numba's ``generic`` CPU of the architecture
    (:data:`PORTABLE_CPU_NAME`), so that a cache built on one machine is valid on
    every machine of that architecture. Measured on the 8-step walk: the same speed
    as the host CPU's code (24.6k against 23.6k steps/s) and bit-identical
    trajectories (``docs/architecture.md``, "Kernel cache").
Shipped kernels
    ``twistwalk/_kernel_cache.zip`` (built by ``python -m twistwalk._ship_kernels
    ship``; a manifest gives the numba version, the Python cache tag, the machine,
    the CPU name, the kernel digest and the hash of every source file) holds the
    portable kernels of the default scenarios. :func:`install_shipped_cache` unpacks
    it into the user cache directory once per archive, when the manifest matches the
    running interpreter and the sources:
    a fresh install starts without compiling. Anything else compiles, with the
    notice.
Cold notice
    :func:`announce_compile` prints ``compiling kernels (first run only, about N
    s)…`` once per process, before the first compile, when a kernel has no cache
    entry for this CPU on disk yet.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import platform
import sys
from collections.abc import Iterable, Mapping
from pathlib import Path, PurePosixPath
from typing import Any, TextIO

__all__ = [
    "COLD_COMPILE_S",
    "MANIFEST_NAME",
    "PACKAGE_DIR",
    "PORTABLE_CPU_NAME",
    "SHIPPED_ARCHIVE",
    "announce_compile",
    "cache_is_warm",
    "configure_cache_dir",
    "install_shipped_cache",
    "kernel_cache_subdir",
    "kernel_sources_digest",
    "KERNEL_SOURCES",
    "manifest_mismatch",
    "read_manifest",
    "running_environment",
    "source_sha256",
]

#: Cold compile of the simulator and controller kernels for the portable CPU: 46 s
#: measured on an idle 2-core machine, up to 117 s under load (host CPU).
COLD_COMPILE_S = 60
#: The ``twistwalk`` package directory.
PACKAGE_DIR = Path(__file__).resolve().parent
#: The portable kernels shipped inside the package (module docstring).
SHIPPED_ARCHIVE = PACKAGE_DIR / "_kernel_cache.zip"
#: The archive member describing what the kernels were built for.
MANIFEST_NAME = "manifest.json"
#: numba's CPU name for code that runs on every CPU of the architecture.
PORTABLE_CPU_NAME = "generic"
_CACHE_SUFFIXES = (".nbi", ".nbc")
#: The package files (relative to it) that the compiled kernels are made of: every module
#: with ``cache=True`` kernels and every twistwalk module they import (their constants are
#: compiled in). ``tests/sim/test_kernel_cache.py`` checks that the list is complete.
KERNEL_SOURCES: tuple[str, ...] = (
    "control/_kernels/__init__.py",
    "control/_kernels/dynamics.py",
    "control/_kernels/layout.py",
    "control/_kernels/packed.py",
    "control/_kernels/qp.py",
    "control/_kernels/walking.py",
    "errors.py",
    "model/biped.py",
    "model/conventions.py",
    "model/feet.py",
    "model/symbolic.py",
    "model/urdf.py",
    "robots/declarations.py",
    "robots/description.py",
    "robots/registry.py",
    "sim/_kernels/__init__.py",
    "sim/_kernels/closed_loop.py",
    "sim/_kernels/kinematics.py",
    "sim/_kernels/layout.py",
    "sim/_kernels/linalg.py",
    "sim/_kernels/modes.py",
    "sim/_kernels/mujoco_loop.py",
    "sim/_kernels/packed.py",
    "sim/_kernels/pgs.py",
    "sim/_kernels/stages.py",
    "sim/contact.py",
    "sim/events.py",
)
_announced = False
#: Dispatchers found cached for this CPU, by id (held, so that an id is never reused).
_warm: dict[int, Any] = {}


def _user_cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "twistwalk" / "numba"


def kernel_sources_digest(package_dir: Path = PACKAGE_DIR) -> str:
    """Return the hash (16 hex digits) of the :data:`KERNEL_SOURCES` files of ``package_dir``."""
    h = hashlib.sha256()
    for rel in KERNEL_SOURCES:
        path = package_dir / rel
        h.update(rel.encode() + b"\0")
        h.update(path.read_bytes() if path.is_file() else b"<missing>")
        h.update(b"\0")
    return h.hexdigest()[:16]


@functools.lru_cache(maxsize=1)
def kernel_cache_subdir() -> str:
    """Return the directory of this package's kernels inside the cache directory."""
    return f"kernels-{kernel_sources_digest()}"


def configure_cache_dir() -> Path:
    """Set ``NUMBA_CACHE_DIR`` and the portable CPU (unless set); returns the cache directory.

    Only environment variables: numba is not imported. The locator is registered and
    the shipped kernels are unpacked (:func:`_numba_imported`) when numba is imported,
    or now if it already was.
    """
    global _cache_dir
    current = os.environ.get("NUMBA_CACHE_DIR")
    path = Path(current) if current else _user_cache_dir()
    if not current:
        os.environ["NUMBA_CACHE_DIR"] = str(path)
    if "NUMBA_CPU_NAME" not in os.environ and "numba" not in sys.modules:
        # once numba's CPU target exists its CPU cannot change: only before numba's import
        os.environ["NUMBA_CPU_NAME"] = PORTABLE_CPU_NAME
    if not current and "numba" in sys.modules:  # numba read its configuration: re-read it
        from numba.core import config

        config.reload_config()
    _cache_dir = path
    caching = sys.modules.get(_NUMBA_CACHING)
    if caching is not None:  # numba is imported already
        _numba_imported(caching)
    elif not any(isinstance(f, _NumbaImportHook) for f in sys.meta_path):
        sys.meta_path.insert(0, _NumbaImportHook())
    return path


#: The numba module whose import runs :func:`_numba_imported` (it holds the locators).
_NUMBA_CACHING = "numba.core.caching"
#: The cache directory of the last :func:`configure_cache_dir`.
_cache_dir: Path | None = None


def _numba_imported(caching: Any) -> None:
    """Register the package's locator in numba's ``caching`` module, unpack the shipped kernels."""
    _register_locator(caching)
    install_shipped_cache(_user_cache_dir() if _cache_dir is None else _cache_dir)


class _NumbaImportHook:
    """A ``sys.meta_path`` finder: :func:`_numba_imported` right after ``numba.core.caching``.

    numba's own finder finds the module; its loader's ``exec_module`` is wrapped for
    that one execution (the wrapper is removed after it), and the hook leaves
    ``sys.meta_path``. Nothing else is imported through it.
    """

    def find_spec(self, fullname: str, path: Any = None, target: Any = None) -> Any:
        if fullname != _NUMBA_CACHING:
            return None
        for finder in list(sys.meta_path):
            find = getattr(finder, "find_spec", None)
            if finder is self or find is None:
                continue
            spec = find(fullname, path, target)
            if spec is not None:
                break
        else:
            return None
        loader = spec.loader
        if loader is None or not hasattr(loader, "exec_module"):
            return spec
        exec_module = loader.exec_module

        def exec_then_register(module: Any) -> None:
            try:
                exec_module(module)
            finally:
                loader.__dict__.pop("exec_module", None)
                if self in sys.meta_path:
                    sys.meta_path.remove(self)
            _numba_imported(module)

        try:
            loader.exec_module = exec_then_register  # this loader instance only
        except AttributeError:  # a loader without an instance dict: numba's own locators
            return None
        return spec


def _register_locator(caching: Any = None) -> None:
    """Put :class:`PackageLocator` first in numba's locators (``caching``: numba's module)."""
    try:
        if caching is None:
            from numba.core import caching

        UserProvidedCacheLocator = caching.UserProvidedCacheLocator
        impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl  # numba >= 0.61 / older
        locators = impl._locator_classes
    except (ImportError, AttributeError):  # a numba without these internals: its locators
        return
    if any(getattr(c, "_twistwalk", False) for c in locators):
        return

    class PackageLocator(UserProvidedCacheLocator):
        """numba's user-directory locator, with the sub-path taken inside the package."""

        _twistwalk = True

        @classmethod
        def get_suitable_cache_subpath(cls, py_file: str) -> str:
            inside = Path(py_file).resolve().parent.relative_to(PACKAGE_DIR.parent)
            return str(Path(kernel_cache_subdir()) / inside)

        @classmethod
        def from_function(cls, py_func: Any, py_file: str) -> Any:
            try:
                Path(py_file).resolve().relative_to(PACKAGE_DIR)
            except (ValueError, OSError):
                return None  # not ours: numba's own locators
            return super().from_function(py_func, py_file)

    globals()["PackageLocator"] = PackageLocator
    locators.insert(0, PackageLocator)


def running_environment() -> dict[str, str]:
    """Return what a shipped kernel must have been built for: numba, Python, machine, CPU name."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        numba_version = version("numba")
    except PackageNotFoundError:
        numba_version = "none"
    return {
        "numba": numba_version,
        "python_cache_tag": str(sys.implementation.cache_tag),
        "machine": platform.machine(),
        "system": platform.system(),
        "cpu_name": os.environ.get("NUMBA_CPU_NAME", "host"),
        "kernel_digest": kernel_sources_digest(),
    }


def read_manifest(archive: Path = SHIPPED_ARCHIVE) -> dict[str, Any] | None:
    """Return the shipped archive's manifest, or None when there is no readable archive."""
    import zipfile

    try:
        with zipfile.ZipFile(archive) as zf:
            return json.loads(zf.read(MANIFEST_NAME))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None


def manifest_mismatch(manifest: Mapping[str, Any], env: Mapping[str, str]) -> list[str]:
    """Return where the shipped kernels differ from ``env``: "field: shipped != here"."""
    return [
        f"{key}: {manifest.get(key)} != {value}"
        for key, value in env.items()
        if manifest.get(key) != value
    ]


def install_shipped_cache(user_dir: Path, archive: Path | None = None) -> int:
    """Unpack the shipped kernels into ``user_dir`` once per archive; return how many files.

    Nothing is unpacked when there is no archive, when its manifest does not match
    :func:`running_environment`, or when this archive was unpacked already (a marker
    file named after its id). Files are written to a temporary name and renamed, so a
    concurrent process never reads half a file; an unwritable directory unpacks
    nothing (numba then compiles).
    """
    import zipfile

    archive = SHIPPED_ARCHIVE if archive is None else archive
    manifest = read_manifest(archive)
    if manifest is None or manifest_mismatch(manifest, running_environment()):
        return 0
    user_dir = user_dir / kernel_cache_subdir()
    marker = user_dir / f".shipped-{manifest.get('id', 'unknown')}"
    if marker.exists():
        return 0
    count = 0
    try:
        with zipfile.ZipFile(archive) as zf:
            for name in zf.namelist():
                rel = PurePosixPath(name)
                if rel.suffix not in _CACHE_SUFFIXES or rel.is_absolute() or ".." in rel.parts:
                    continue
                dest = user_dir.joinpath(*rel.parts)
                dest.parent.mkdir(parents=True, exist_ok=True)
                tmp = dest.with_name(f"{dest.name}.{os.getpid()}.tmp")
                tmp.write_bytes(zf.read(name))
                os.replace(tmp, dest)
                count += 1
        marker.write_text(json.dumps({k: v for k, v in manifest.items() if k != "sources"}) + "\n")
    except (OSError, zipfile.BadZipFile):
        return count
    return count


def source_sha256(path: Path) -> str:
    """Return the hash numba stamps a cache index with (numba >= 0.61): sha256 of the bytes."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _has_entry_for_this_cpu(dispatcher: Any) -> bool:
    index = dispatcher._cache._cache_file._load_index()  # {} when absent or stale
    magic = dispatcher.targetctx.codegen().magic_tuple()
    return any(key[1] == magic for key in index)


def cache_is_warm(dispatchers: Iterable[Any]) -> bool:
    """Whether every dispatcher has a valid cache entry for this CPU on disk (False if unknown)."""
    try:
        return all(_has_entry_for_this_cpu(d) for d in dispatchers)
    except (AttributeError, TypeError, IndexError, OSError):  # a numba without these internals
        return False


def announce_compile(dispatchers: Iterable[Any], stream: TextIO | None = None) -> bool:
    """Print the cold-cache line once per process if a dispatcher is not cached yet.

    Returns whether the line was printed by this call.
    """
    global _announced
    pending = [d for d in dispatchers if id(d) not in _warm]
    if _announced or not pending:
        return False
    if cache_is_warm(pending):  # checked once per dispatcher and process
        _warm.update((id(d), d) for d in pending)
        return False
    _announced = True
    out = sys.stderr if stream is None else stream
    out.write(f"compiling kernels (first run only, about {COLD_COMPILE_S} s)\u2026\n")
    out.flush()
    return True
