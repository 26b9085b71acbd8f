"""Backwards-compatible re-exports of the 3D view, which lives in four modules.

The former ``meshcat_view`` module was split by concern; every name it had is
still importable from here and from :mod:`twistwalk.viz`:

* :mod:`twistwalk.viz.motion` — the walk shown: :class:`WalkMotion`, run and
  reference loading (:func:`load_run`, :func:`reference_walk`,
  :func:`load_reference_walk`), :func:`resample`, :func:`find_footprints`;
* :mod:`twistwalk.viz.scene` — the meshcat geometry and animation:
  :func:`build_scene`, :class:`SceneInfo`;
* :mod:`twistwalk.viz.server` — the local meshcat/tornado server
  (:func:`start_meshcat_server`, :class:`MeshcatServer`) and meshcat as an
  optional dependency (:func:`import_meshcat`, :class:`ViewerDependencyError`);
* :mod:`twistwalk.viz.view` — the :class:`MeshcatView` API.

New code should import from those modules (or from :mod:`twistwalk.viz`).
"""

from twistwalk.viz.motion import (
    CONTACT_HEIGHT_TOL_M,
    DEFAULT_FPS,
    RUN_KEYS_OPTIONAL,
    RUN_KEYS_REQUIRED,
    Footprint,
    Frames,
    WalkMotion,
    contacts_from_heights,
    corner_positions,
    find_footprints,
    load_reference_walk,
    load_run,
    read_run_arrays,
    reference_walk,
    resample,
)
from twistwalk.viz.scene import (
    DEFAULT_FORCE_SCALE_M_PER_N,
    LANE_SPACING_M,
    ROBOT_NODE,
    SceneInfo,
    build_scene,
)
from twistwalk.viz.server import (
    DEFAULT_HOST,
    INSTALL_HINT,
    MeshcatServer,
    ViewerDependencyError,
    ViewerServerError,
    import_meshcat,
    start_meshcat_server,
)
from twistwalk.viz.view import MeshcatView

__all__ = [
    "CONTACT_HEIGHT_TOL_M",
    "DEFAULT_FORCE_SCALE_M_PER_N",
    "DEFAULT_FPS",
    "DEFAULT_HOST",
    "Footprint",
    "Frames",
    "INSTALL_HINT",
    "LANE_SPACING_M",
    "MeshcatServer",
    "MeshcatView",
    "ROBOT_NODE",
    "RUN_KEYS_OPTIONAL",
    "RUN_KEYS_REQUIRED",
    "SceneInfo",
    "ViewerDependencyError",
    "ViewerServerError",
    "WalkMotion",
    "build_scene",
    "contacts_from_heights",
    "corner_positions",
    "find_footprints",
    "import_meshcat",
    "load_reference_walk",
    "load_run",
    "read_run_arrays",
    "reference_walk",
    "resample",
    "start_meshcat_server",
]
