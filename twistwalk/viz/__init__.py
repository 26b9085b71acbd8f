"""Looking at results: the Meshcat 3D view and its static HTML export.

meshcat is optional (``pip install "twistwalk[viz]"``): importing this package
does not import it; the functions that need it raise
:class:`~twistwalk.viz.server.ViewerDependencyError` with the install hint.

Modules: :mod:`~twistwalk.viz.motion` (the walk shown: runs, references,
resampling, footprints), :mod:`~twistwalk.viz.scene` (the meshcat geometry and
animation), :mod:`~twistwalk.viz.server` (the local meshcat server),
:mod:`~twistwalk.viz.view` (:class:`MeshcatView`), :mod:`~twistwalk.viz.html_export`,
:mod:`~twistwalk.viz.overlay`, :mod:`~twistwalk.viz.runs`, :mod:`~twistwalk.viz.plots`;
:mod:`~twistwalk.viz.meshcat_view` re-exports the names of the former single module.
"""

import importlib
from typing import Any

#: Where each name of the package lives: imported on first use (PEP 562), so that a
#: module of the package (``twistwalk.viz.plots`` in a figure worker) imports alone.
_HOMES = {
    "html_export": ("HtmlExport", "export_html"),
    "motion": ("DEFAULT_FPS", "Footprint", "Frames", "WalkMotion", "contacts_from_heights",
               "corner_positions", "find_footprints", "load_reference_walk", "load_run",
               "read_run_arrays", "reference_walk", "resample"),
    "overlay": ("OVERLAY_JS", "RunTexts", "fall_banner", "inject_overlay", "run_texts"),
    "runs": ("ShownRun", "find_runs", "load_shown_run", "select_runs"),
    "scene": ("LANE_SPACING_M", "ROBOT_NODE", "SceneInfo", "build_scene"),
    "server": ("DEFAULT_HOST", "INSTALL_HINT", "MeshcatServer", "ViewerDependencyError",
               "ViewerServerError", "import_meshcat", "start_meshcat_server"),
    "view": ("MeshcatView",),
}  # fmt: skip
_HOME_OF = {name: module for module, names in _HOMES.items() for name in names}


def __getattr__(name: str) -> Any:
    """Import the submodule that defines ``name`` on first use."""
    module = _HOME_OF.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_HOME_OF])


__all__ = [
    "DEFAULT_FPS",
    "DEFAULT_HOST",
    "Footprint",
    "Frames",
    "HtmlExport",
    "INSTALL_HINT",
    "LANE_SPACING_M",
    "MeshcatServer",
    "OVERLAY_JS",
    "MeshcatView",
    "ROBOT_NODE",
    "RunTexts",
    "SceneInfo",
    "ShownRun",
    "ViewerDependencyError",
    "ViewerServerError",
    "WalkMotion",
    "build_scene",
    "contacts_from_heights",
    "corner_positions",
    "export_html",
    "fall_banner",
    "find_footprints",
    "find_runs",
    "import_meshcat",
    "inject_overlay",
    "load_reference_walk",
    "load_run",
    "load_shown_run",
    "read_run_arrays",
    "reference_walk",
    "resample",
    "run_texts",
    "select_runs",
    "start_meshcat_server",
]
