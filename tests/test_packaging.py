import importlib.metadata as md
import json

import pytest

import twistwalk


def _is_editable():
    dist = md.distribution("twistwalk")
    text = dist.read_text("direct_url.json")
    return bool(text) and json.loads(text).get("dir_info", {}).get("editable", False)


def test_urdf_ships_inside_the_installed_package():
    """A wheel install must find the URDF without the source tree."""
    if _is_editable():
        pytest.skip("editable install: the URDF is read from the source tree")
    files = [str(f) for f in md.distribution("twistwalk").files or []]
    assert "twistwalk/data/biped7.urdf" in files
    assert twistwalk.__version__ == md.version("twistwalk")


def test_portable_kernels_ship_inside_the_installed_package():
    """A wheel install carries the shipped kernel cache (twistwalk/_numba_cache.py)."""
    if _is_editable():
        pytest.skip("editable install: the archive is read from the source tree")
    files = [str(f) for f in md.distribution("twistwalk").files or []]
    assert "twistwalk/_kernel_cache.zip" in files
