"""Writing walking runs: ``summary.json``, ``run.npz`` and the figures (atomic writes).

Layout of ``twistwalk simulate --out DIR`` (:func:`write_runs`)::

    DIR/summary.json          the runs compared; "files" lists every file the command owns
    DIR/<name>/summary.json   one run's report
    DIR/<name>/run.npz        its recording
    DIR/<name>/*.png          its figures

:func:`check_output_dir` checks the directory and every file before any work;
:func:`remove_owned` removes, for ``--overwrite``, only the files that an
earlier top-level ``summary.json`` lists. Every file is written to a temporary
file in its directory and renamed over the target (no half-written file), with
the mode the umask gives.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from twistwalk.output_paths import (
    OutputDirError,
    _first_existing,
    _writable,
    check_output_file,
)
from twistwalk.viz.drawer import (  # the figures' workers (a light module), re-exported
    _LONGEST_FIRST,
    FigureDrawer,
    _cores,
    _draw_png,  # noqa: F401
    _warm_up_jobs,  # noqa: F401
)
from twistwalk.viz.drawer import figure_jobs as _figure_jobs  # noqa: F401

if TYPE_CHECKING:
    from twistwalk.pipeline.scenario import ScenarioResult

__all__ = [
    "BYTES_PER_SAMPLE",
    "FigureDrawer",
    "OutputDirError",
    "check_output_dir",
    "check_output_file",
    "estimate_memory_bytes",
    "planned_files",
    "remove_owned",
    "run_files",
    "write_npz",
    "write_outputs",
    "write_runs",
]


#: Bytes held in memory per simulated sample and run: the run record is 1.08 kB per
#: sample (measured on the default scenario's run.npz arrays); the simulator's trace and
#: result and the controller's log hold about as much again, copies included; rounded
#: up. :func:`estimate_memory_bytes` uses it.
BYTES_PER_SAMPLE = 3000


def estimate_memory_bytes(samples: int, runs: int = 1) -> int:
    """Memory that ``runs`` runs of ``samples`` simulated samples each hold (bytes, estimate)."""
    return int(samples) * int(runs) * BYTES_PER_SAMPLE


def run_files(figures: bool) -> list[str]:
    """Names of the files of one run directory."""
    from twistwalk.viz.plots import FIGURES

    return sorted(["summary.json", "run.npz", *(FIGURES if figures else ())])


def planned_files(run_names: Sequence[str], figures: bool) -> list[str]:
    """Every file (relative to ``--out``) that :func:`write_runs` writes."""
    names = ["summary.json"]
    for run in run_names:
        names += [f"{run}/{f}" for f in run_files(figures)]
    return names


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _atomic_write(path: Path, write: Callable[[Any], None], binary: bool) -> None:
    """Write ``path`` through a temporary file in its directory, then rename it over."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb" if binary else "w") as fh:
            write(fh)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _owned_files(out: Path) -> list[str] | None:
    """Return the "files" of an earlier ``out/summary.json`` (None if there is none)."""
    path = out / "summary.json"
    if not path.is_file():
        return None
    try:
        files = json.loads(path.read_text()).get("files")
    except (OSError, ValueError, AttributeError):
        return None
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        return None
    return files


def check_output_dir(
    out: str | Path, files: Sequence[str], overwrite: bool, flag: str = "--out"
) -> None:
    """Check that ``files`` (relative to ``out``) can be written; raise OutputDirError if not.

    ``out`` must be a directory or creatable (its first existing ancestor a
    writable directory); an existing one must be writable and must not hold an
    earlier run (a ``summary.json`` or any of ``files``) unless ``overwrite``.
    Creates nothing.
    """
    out = Path(out)
    name = str(out)
    if out.exists() and not out.is_dir():
        raise OutputDirError(f"{flag} {name!r} is a file, not a directory; give a directory")
    base = _first_existing(out)
    if not base.is_dir():
        raise OutputDirError(
            f"{flag} {name!r} cannot be created: {str(base)!r} is a file; give another directory"
        )
    if not _writable(base):
        where = "" if base == out else f" (its parent {str(base)!r} is not writable)"
        raise OutputDirError(
            f"{flag} {name!r} is not writable{where}; choose a writable directory with {flag}"
        )
    if not out.is_dir():
        return
    for rel in files:
        p = out / rel
        if p.exists() and p.is_dir():
            raise OutputDirError(
                f"{flag} {name!r}: {rel!r} is a directory; remove it or choose another {flag}"
            )
        if p.parent.is_dir() and p.parent != out and not _writable(p.parent):
            raise OutputDirError(
                f"{flag} {name!r}: {str(p.parent)!r} is not writable; "
                f"choose a writable directory with {flag}"
            )
    earlier = [rel for rel in ["summary.json", *files] if (out / rel).exists()]
    if earlier and not overwrite:
        raise OutputDirError(
            f"{flag} {name!r} holds an earlier run ({earlier[0]}); pass --overwrite to "
            f"replace its files, or choose another {flag}"
        )


def remove_owned(out: str | Path, files: Sequence[str] = ()) -> list[str]:
    """Remove the files an earlier run in ``out`` owns (its manifest) and ``files``.

    Only those files; a run subdirectory left empty is removed too. Returns the
    removed paths (relative).
    """
    out = Path(out)
    owned = list(dict.fromkeys([*(_owned_files(out) or []), *files]))
    removed = []
    for rel in owned:
        p = out / rel
        if ".." in Path(rel).parts or Path(rel).is_absolute():
            continue  # a manifest never names files outside out
        if p.is_file() or p.is_symlink():
            p.unlink()
            removed.append(rel)
    for parent in sorted({(out / r).parent for r in removed}, reverse=True):
        if parent != out and parent.is_dir() and not any(parent.iterdir()):
            parent.rmdir()
    return removed


#: An array of ``run.npz`` is deflated when a trial on its first bytes
#: (:data:`_TRIAL_BYTES`, fast zlib level 1) shrinks to at most this fraction, else
#: stored: the recorded floats hardly compress (the featured run's 30 MB to 24.5 MB
#: in 1.2 s, all arrays deflated; 27.2 MB in 0.2 s so).
_DEFLATE_BELOW = 0.75
_TRIAL_BYTES = 1 << 16
#: zlib level of the deflated arrays: the fastest (the featured run's file 0.2 % larger
#: than at the default level 6, written in 0.16 s instead of 0.25 s; the same arrays).
_DEFLATE_LEVEL = 1


def write_npz(fh: Any, arrays: Mapping[str, np.ndarray]) -> None:
    """Write ``arrays`` as an ``.npz`` (what :func:`numpy.savez` writes) to a binary file.

    Each member ``<name>.npy`` holds :func:`numpy.lib.format.write_array`'s bytes;
    it is deflated (zlib level :data:`_DEFLATE_LEVEL`) when it compresses well
    (:data:`_DEFLATE_BELOW`), stored otherwise. :func:`numpy.load`
    reads both alike: the arrays are the same whichever way a member is kept.
    """
    import io
    import zipfile
    import zlib

    with zipfile.ZipFile(fh, mode="w", allowZip64=True) as zf:
        for name, value in arrays.items():
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.asanyarray(value), allow_pickle=False)
            data = buf.getbuffer()
            trial = data[:_TRIAL_BYTES]
            small = len(zlib.compress(trial, 1)) <= _DEFLATE_BELOW * len(trial)
            method = zipfile.ZIP_DEFLATED if small else zipfile.ZIP_STORED
            zf.writestr(f"{name}.npy", data, compress_type=method, compresslevel=_DEFLATE_LEVEL)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def _write_json(path: Path, obj: Any) -> None:
    text = json.dumps(obj, indent=2, default=_json_default, allow_nan=False)
    _atomic_write(path, lambda fh: fh.write(text + "\n"), False)


def _write_pngs(pngs: Mapping[str, bytes], out: Path) -> dict[str, Path]:
    """Write PNG bytes into ``out`` by file name (atomic writes); the paths."""
    for name, data in pngs.items():
        _atomic_write(out / name, lambda fh, data=data: fh.write(data), True)
    return {name: out / name for name in pngs}


def write_outputs(
    result: ScenarioResult,
    out_dir: str | Path,
    figures: bool | Mapping[str, bytes] = True,
    comparison: dict[str, Any] | None = None,
) -> dict[str, Path]:
    """Write ``summary.json``, ``run.npz`` and the figures into ``out_dir``; return the paths.

    ``figures``: True draws them (:class:`FigureDrawer`), False none; a mapping
    gives their PNG bytes by file name, drawn already (:meth:`FigureDrawer.pngs`).

    ``run.npz`` holds the whole recording, with ``post_fall`` marking the
    samples simulated after a detected fall (excluded from every metric).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if figures is True:
        with FigureDrawer(workers=min(_cores(), len(_LONGEST_FIRST)), warm_up=False) as drawer:
            drawer.submit("run", result)
            npz = _write_run_npz(result, out)  # while the figures are drawn
            figures = drawer.pngs("run")
    else:
        npz = _write_run_npz(result, out)
    return {**_write_run_rest(result, out, figures or {}, comparison), "run.npz": npz}


def _write_run_npz(result: ScenarioResult, out: Path) -> Path:
    """Write the run's ``run.npz`` into ``out``; its path."""
    arrays = result.run_full.to_npz_dict()
    arrays["post_fall"] = result.post_fall
    _atomic_write(out / "run.npz", lambda fh: write_npz(fh, arrays), True)
    return out / "run.npz"


def _write_run_rest(
    result: ScenarioResult, out: Path, pngs: Mapping[str, bytes], comparison: dict | None
) -> dict[str, Path]:
    """Write the figures' PNG bytes and then ``summary.json`` (its "files" with run.npz)."""
    paths = _write_pngs(pngs, out)
    summary = dict(result.summary)
    if comparison is not None:
        summary["comparison"] = comparison
    summary["files"] = sorted(["summary.json", "run.npz", *paths])
    _write_json(out / "summary.json", summary)
    paths["summary.json"] = out / "summary.json"
    return paths


def write_runs(
    results: Mapping[str, ScenarioResult],
    out_dir: str | Path,
    top: dict[str, Any],
    figures: bool = True,
    drawer: FigureDrawer | None = None,
) -> dict[str, Path]:
    """Write every run into ``out_dir/<name>/`` and ``out_dir/summary.json`` (``top`` + files).

    The top-level ``summary.json`` gets ``"runs"`` (each run's directory,
    verdict and fall) and ``"files"``, the manifest of every file written
    (relative to ``out_dir``), which ``--overwrite`` removes. Returns the
    paths by relative name.

    ``drawer``: the :class:`FigureDrawer` that the runs were submitted to as they
    ended (the runs not submitted are submitted here); None: one is made here.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: dict[str, Path] = {}
    own = drawer is None and figures
    if own:
        drawer = FigureDrawer(workers=min(_cores(), len(_LONGEST_FIRST)), warm_up=False)
    try:
        if figures:  # every run's figures at once, in parallel
            for name, res in results.items():
                if not drawer.submitted(name):
                    drawer.submit(name, res)
        for name, res in results.items():  # while the figures are drawn
            (out / name).mkdir(parents=True, exist_ok=True)
            paths[f"{name}/run.npz"] = _write_run_npz(res, out / name)
        for name, res in results.items():
            pngs = drawer.pngs(name) if figures else {}
            for rel, p in _write_run_rest(res, out / name, pngs, None).items():
                paths[f"{name}/{rel}"] = p
    finally:
        if own:
            drawer.close()
    summary = dict(top)
    summary["runs"] = {
        name: {
            "dir": name,
            "fell": res.summary["fell"],
            "fall_time_s": res.summary["fall_time_s"],
            "fall_reason": res.summary["fall_reason"],
            "verdict": res.summary["verdict"],
        }
        for name, res in results.items()
    }
    summary["files"] = sorted(["summary.json", *paths])
    _write_json(out / "summary.json", summary)
    paths["summary.json"] = out / "summary.json"
    return paths
