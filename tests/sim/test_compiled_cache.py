"""The numba cache directory and the cold-cache notice (twistwalk._numba_cache)."""

import io
import os
from types import SimpleNamespace

import twistwalk._numba_cache as nc


def _dispatcher(index_path, magic=("x86_64", "generic", "")):
    """A stand-in for a numba dispatcher: an index file holding one entry for ``magic``."""

    def load_index():
        return {("sig", magic, ("h", "h")): "f.nbc"} if os.path.exists(index_path) else {}

    return SimpleNamespace(
        _cache=SimpleNamespace(_cache_file=SimpleNamespace(_load_index=load_index)),
        targetctx=SimpleNamespace(
            codegen=lambda: SimpleNamespace(magic_tuple=lambda: ("x86_64", "generic", ""))
        ),
    )


def test_cache_dir_default_and_override(monkeypatch, tmp_path):
    from numba.core import config

    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    try:
        path = nc.configure_cache_dir()
        assert path == tmp_path / "twistwalk" / "numba"
        assert os.environ["NUMBA_CACHE_DIR"] == str(path)
        assert config.CACHE_DIR == str(path)  # numba was imported already: re-read
        monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
        assert nc.configure_cache_dir() == tmp_path / "mine"  # a user's setting is kept
    finally:
        monkeypatch.undo()
        config.reload_config()


def test_notice_printed_once_and_only_when_cold(monkeypatch, tmp_path):
    monkeypatch.setattr(nc, "_announced", False)
    monkeypatch.setattr(nc, "_warm", {})
    warm = tmp_path / "f.nbi"
    warm.write_bytes(b"")
    out = io.StringIO()
    assert not nc.announce_compile([_dispatcher(str(warm))], out)
    assert out.getvalue() == ""
    cold = [_dispatcher(str(warm)), _dispatcher(str(tmp_path / "missing.nbi"))]
    assert nc.announce_compile(cold, out)
    assert (
        out.getvalue() == f"compiling kernels (first run only, about {nc.COLD_COMPILE_S} s)\u2026\n"
    )
    assert not nc.announce_compile(cold, out)  # once per process
    assert out.getvalue().count("\n") == 1


def test_a_dispatcher_found_warm_is_not_checked_again(monkeypatch, tmp_path):
    monkeypatch.setattr(nc, "_announced", False)
    monkeypatch.setattr(nc, "_warm", {})
    index = tmp_path / "f.nbi"
    index.write_bytes(b"")
    d = _dispatcher(str(index))
    assert not nc.announce_compile([d], io.StringIO())
    index.unlink()  # would now count as cold, but it was found warm in this process
    assert not nc.announce_compile([d], io.StringIO())
    assert nc.announce_compile([_dispatcher(str(index))], io.StringIO())  # a new one is checked


def test_unknown_numba_internals_count_as_cold():
    assert not nc.cache_is_warm([object()])


def test_an_index_without_an_entry_for_this_cpu_counts_as_cold(tmp_path):
    index = tmp_path / "f.nbi"
    index.write_bytes(b"")
    assert nc.cache_is_warm([_dispatcher(str(index))])
    assert not nc.cache_is_warm([_dispatcher(str(index), magic=("x86_64", "skylake", "+avx"))])


def test_kernel_cache_path_is_inside_the_package_not_the_install_path():
    """The kernels cache under <cache dir>/kernels-<digest>/twistwalk/<subpackage> (any install)."""
    from numba.core import config

    from twistwalk.control._kernels.walking import controller_call
    from twistwalk.sim._kernels.stages import step

    for dispatcher, sub in ((step, "sim/_kernels"), (controller_call, "control/_kernels")):
        path = dispatcher._cache._cache_path
        assert path == os.path.join(
            config.CACHE_DIR, nc.kernel_cache_subdir(), "twistwalk", *sub.split("/")
        )
