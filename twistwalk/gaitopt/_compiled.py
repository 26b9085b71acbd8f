"""The gait NLP from a few small functions mapped over the grid, compiled and cached on disk.

The gait problem is *block separable*: every nonlinear row of g and every term
of the cost depends on the variables of one collocation point, of one interval
or of the boundary (t = 0 and t = T). A :class:`Family` is one such block: a
small SX function ``val(x, w) -> (y, c, c_J)`` of its local variables x (a fixed
set of entries of the NLP's x, one column of ``index`` per instance) and
parameters w (one column per instance), with its Jacobian, cost gradient and
Lagrangian-Hessian functions derived *once*, in SX, on the block alone. The NLP
functions IPOPT calls (f, g, ∇f, the Jacobian of g, the upper triangle of the
Hessian of the Lagrangian) are MX graphs of those functions mapped over their
instances with ``Function.map(M, "serial")`` and scattered into the global
sparse patterns by constant index arrays (:func:`nlp_functions`). Their build
time does not depend on the number of intervals, unlike the expansion of the
whole graph to SX.

The block functions are saved (CasADi serialisation) in a cache directory, and
the heavy ones — those of the collocation point, called 2N + 1 times per
evaluation — are also compiled to C with CasADi's code generator and ``gcc`` and
loaded with :func:`casadi.external` (:func:`load_or_build`). Without a C
compiler (or with ``TWISTWALK_NO_COMPILER=1``) the saved SX functions run in
CasADi's virtual machine (same values, slower). A cache entry is keyed by the
hash of everything it depends on (the caller's key parts: model, options,
CasADi version, formulation version, compiler and flags); its files are written
to a temporary name and renamed (atomic on POSIX), and a manifest with their
SHA-256 is written last and checked before anything is loaded, so a partial or
corrupt entry is rebuilt, never loaded.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as cs
import numpy as np

from twistwalk.errors import ShapeError

#: Environment variable overriding the cache directory.
CACHE_ENV = "TWISTWALK_CACHE_DIR"
#: Environment variable: "1" behaves as if no C compiler were installed (pure-CasADi fallback).
NO_COMPILER_ENV = "TWISTWALK_NO_COMPILER"
#: gcc flags. -O0: the point's Hessian (73k operations) compiles in about 3 s instead of
#: 30 s at -O1, and still evaluates 2.3 times faster than CasADi's virtual machine.
COMPILE_FLAGS = ("-O0", "-fPIC", "-shared")
#: The kinds of block functions, in the order of their outputs.
KINDS = ("val", "jac", "grad", "hess")
#: Map mode of the block functions over their instances (``benchmarks/bench_gaitopt.py``).
MAP_MODE = "serial"

_announced: set[str] = set()


def _say_once(message: str) -> None:
    """Print one line to stderr, once per process."""
    if message not in _announced:
        _announced.add(message)
        print(message, file=sys.stderr, flush=True)


# --------------------------------------------------------------------------- block functions
@dataclass(frozen=True)
class Family:
    """One kind of block, its derived functions and where its instances sit in x.

    Attributes
    ----------
    name : str
        Name of the block (file names of the cache).
    functions : dict[str, casadi.Function]
        ``val(x, w) -> (y, c, c_J)``, ``jac(x, w) -> J = ∂y/∂x`` (sparse),
        ``grad(x, w) -> ∇c`` (sparse), ``hess(x, w, σ, μ) -> triu ∇²(σ c + μᵀy)`` (sparse).
    index : numpy.ndarray
        (local variables, instances) positions in the NLP's x.
    params : numpy.ndarray
        (parameters, instances) values of w.
    """

    name: str
    functions: dict[str, cs.Function]
    index: np.ndarray
    params: np.ndarray

    def __post_init__(self) -> None:
        n_in, n_par = (self.functions["val"].size1_in(i) for i in (0, 1))
        if self.index.shape[0] != n_in or self.params.shape != (n_par, self.index.shape[1]):
            raise ShapeError(
                f"block {self.name!r}: index of shape {self.index.shape} and params of shape "
                f"{self.params.shape} for {n_in} variables and {n_par} parameters per instance"
            )

    @property
    def count(self) -> int:
        """Number of instances."""
        return int(self.index.shape[1])

    @property
    def rows(self) -> int:
        """Rows of y per instance."""
        return int(self.functions["val"].size1_out(0))


def derive(name: str, x: cs.SX, w: cs.SX, y: cs.SX, c: cs.SX, c_J: cs.SX) -> dict[str, cs.Function]:
    """Derive the four block functions of :class:`Family` from the block's expressions."""
    sigma, mu = cs.SX.sym("sigma"), cs.SX.sym("mu", y.numel())
    hess, _ = cs.hessian(sigma * c + cs.dot(mu, y), x)
    return {
        "val": cs.Function(f"{name}_val", [x, w], [y, c, c_J]),
        "jac": cs.Function(f"{name}_jac", [x, w], [cs.jacobian(y, x)]),
        "grad": cs.Function(f"{name}_grad", [x, w], [cs.jacobian(c, x).T]),
        "hess": cs.Function(f"{name}_hess", [x, w, sigma, mu], [cs.triu(hess)]),
    }


# --------------------------------------------------------------------------- NLP assembly
def _mapped(fam: Family, kind: str, X: cs.MX, *extra: cs.MX) -> list[cs.MX]:
    """Evaluate the block function ``kind`` on all instances (outputs side by side)."""
    Xloc = cs.reshape(X[fam.index.ravel(order="F").tolist()], *fam.index.shape)
    fn = fam.functions[kind]
    if fam.count > 1:
        fn = fn.map(fam.count, MAP_MODE)
    out = fn(Xloc, cs.DM(fam.params), *extra)
    return list(out) if isinstance(out, list | tuple) else [out]


def _scatter(
    nrow: int, ncol: int, rows: np.ndarray, cols: np.ndarray, values: cs.MX
) -> tuple[cs.Sparsity, cs.MX]:
    """Sparse (nrow, ncol) matrix: sum of ``values[t]`` at (rows[t], cols[t]); its pattern, nz."""
    key = cols.astype(np.int64) * nrow + rows
    uniq, where = np.unique(key, return_inverse=True)  # column-major order of the pattern
    r, c = (uniq % nrow).astype(int), (uniq // nrow).astype(int)
    colind = np.searchsorted(c, np.arange(ncol + 1)).tolist()
    sp = cs.Sparsity(nrow, ncol, colind, r.tolist())
    if len(uniq) == len(key):  # no duplicates: a permutation of the values
        order = np.empty(len(key), dtype=int)
        order[where] = np.arange(len(key))
        return sp, values[order.tolist()]
    A = cs.DM(cs.Sparsity.triplet(len(uniq), len(key), where.tolist(), list(range(len(key)))), 1.0)
    return sp, cs.mtimes(A, values)


def _triplets(fam: Family, kind: str, src_offset: int) -> tuple[np.ndarray, np.ndarray]:
    """(source row or x row, x column) of each nonzero of the mapped ``kind`` output."""
    sp = fam.functions[kind].sparsity_out(0)
    r, c = (np.asarray(v, dtype=int) for v in sp.get_triplet())
    j = np.repeat(np.arange(fam.count), len(r))
    r, c = np.tile(r, fam.count), np.tile(c, fam.count)
    cols = fam.index[c, j]
    if kind == "jac":
        return src_offset + j * fam.rows + r, cols
    return fam.index[r, j], cols


@dataclass(frozen=True)
class Source:
    """The source vector s(x) = [vec(y) of every family, in order; x]; g = s[perm]."""

    families: Sequence[Family]
    nx: int

    def offsets(self) -> list[int]:
        """Start of each family's rows in s (then x)."""
        out, k = [], 0
        for fam in self.families:
            out.append(k)
            k += fam.rows * fam.count
        return [*out, k]

    def expression(self, X: cs.MX) -> tuple[cs.MX, cs.MX, cs.MX]:
        """(s, objective, cost J) as MX expressions of X."""
        ys, cs_, cjs = [], 0, 0
        for fam in self.families:
            y, c, cj = _mapped(fam, "val", X)
            ys.append(cs.vec(y))
            cs_, cjs = cs_ + cs.sum2(c), cjs + cs.sum2(cj)
        return cs.vertcat(*ys, X), cs_, cjs


@dataclass(frozen=True)
class Linear:
    """The linear terms of an NLP: g = s[perm] + B x and f = scale · (weight · objective + cᵀx).

    ``B`` as triplets (rows, cols, values) of g's rows and x's columns (default: none).
    """

    rows: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    cols: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    values: np.ndarray = field(default_factory=lambda: np.zeros(0))
    cost: np.ndarray | None = None
    objective_weight: float = 1.0

    def __post_init__(self) -> None:
        if not len(self.rows) == len(self.cols) == len(self.values):
            raise ShapeError(
                f"linear terms: {len(self.rows)} rows, {len(self.cols)} columns and "
                f"{len(self.values)} values; give one of each per entry of B"
            )


def _rows_of(perm: np.ndarray, src: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs (t, i) with perm[i] == src[t]: which entries of ``src`` feed which rows of g."""
    order = np.argsort(perm, kind="stable")
    sorted_src = perm[order]
    lo = np.searchsorted(sorted_src, src, "left")
    count = np.searchsorted(sorted_src, src, "right") - lo
    which = np.repeat(np.arange(len(src)), count)
    run_start = np.repeat(np.cumsum(count) - count, count)
    pos = np.repeat(lo, count) + np.arange(len(which)) - run_start
    return which, order[pos]


def _jacobian(
    source: Source, X: cs.MX, perm: np.ndarray, ng: int, lin: Linear
) -> tuple[cs.Sparsity, cs.MX]:
    """∂g/∂x: the blocks' Jacobians (and x's identity) at the rows g takes from s, and B."""
    offsets, nx = source.offsets(), X.numel()
    rows, cols, vals = [], [], []
    for fam, off in zip(source.families, offsets, strict=False):
        r, c = _triplets(fam, "jac", off)
        rows.append(r), cols.append(c), vals.append(_mapped(fam, "jac", X)[0].nz[:])
    rows.append(offsets[-1] + np.arange(source.nx)), cols.append(np.arange(source.nx))
    vals.append(cs.DM.ones(source.nx))
    r, c = np.concatenate(rows), np.concatenate(cols)
    which, grow = _rows_of(perm, r)
    grow = np.concatenate([grow, lin.rows])
    gcol = np.concatenate([c[which], lin.cols])
    values = cs.vertcat(cs.vertcat(*vals)[which.tolist()], cs.DM(lin.values))
    return _scatter(ng, nx, grow, gcol, values)


def _hessian(
    source: Source, X: cs.MX, perm: np.ndarray, lam_g: cs.MX, sigma: cs.MX
) -> tuple[cs.Sparsity, cs.MX]:
    """Upper triangle of ∇²(σ objective + λᵀg), block by block (B x adds nothing)."""
    offsets, ng, nx = source.offsets(), lam_g.numel(), X.numel()
    # multipliers of the rows of s: the sum of those of the rows of g that take them
    PT = cs.DM.triplet(perm.tolist(), list(range(ng)), cs.DM.ones(ng), offsets[-1] + source.nx, ng)
    mu_all = cs.densify(cs.mtimes(PT, lam_g))
    h_rows, h_cols, h_vals = [], [], []
    for fam, off in zip(source.families, offsets, strict=False):
        if fam.functions["hess"].nnz_out(0):
            mu = cs.reshape(mu_all[off : off + fam.rows * fam.count], fam.rows, fam.count)
            hr, hc = _triplets(fam, "hess", off)
            h_rows.append(hr), h_cols.append(hc)
            h_vals.append(_mapped(fam, "hess", X, cs.repmat(sigma, 1, fam.count), mu)[0].nz[:])
    return _scatter(nx, nx, np.concatenate(h_rows), np.concatenate(h_cols), cs.vertcat(*h_vals))


def nlp_functions(
    source: Source,
    perm: np.ndarray,
    cost_scale: float,
    nx: int | None = None,
    lin: Linear | None = None,
) -> dict[str, cs.Function]:
    """Build the NLP's functions, g = s[perm] + B x, f = cost_scale · (w · objective + cᵀx).

    ``nx`` (default: the source's) may add variables after those of the blocks
    (the slacks of the elastic problem), which enter through ``lin`` only.

    Returns ``f``, ``g`` and ``objective``, ``cost`` (of x), ``grad_f`` (x, p) -> (f, ∇f),
    ``jac_g`` (x, p) -> (g, ∂g/∂x), ``hess_lag`` (x, p, lam_f, lam_g) -> triu Hessian,
    in the signatures of nlpsol's options.
    """
    lin = lin if lin is not None else Linear()
    nx, ng = nx if nx is not None else source.nx, len(perm)
    X, P = cs.MX.sym("x", nx), cs.MX.sym("p", 0)
    lam_f, lam_g = cs.MX.sym("lam_f"), cs.MX.sym("lam_g", ng)
    s, objective, cost = source.expression(X[: source.nx])
    g = s[perm.tolist()]
    c_lin = np.zeros(nx) if lin.cost is None else np.asarray(lin.cost, float)
    f = cost_scale * (lin.objective_weight * objective + cs.dot(cs.DM(c_lin), X))
    if len(lin.rows):
        B = cs.DM.triplet(lin.rows.tolist(), lin.cols.tolist(), cs.DM(lin.values), ng, nx)
        g = g + cs.mtimes(B, X)
    offsets = source.offsets()
    sp_j, nz_j = _jacobian(source, X, perm, ng, lin)
    sigma = cost_scale * lin.objective_weight * lam_f
    sp_h, nz_h = _hessian(source, X, perm, lam_g, sigma)
    g_rows, g_vals = [], []
    for fam, off in zip(source.families, offsets, strict=False):
        if fam.functions["grad"].nnz_out(0):
            g_rows.append(_triplets(fam, "grad", off)[0])
            g_vals.append(_mapped(fam, "grad", X)[0].nz[:])
    rows = np.concatenate(g_rows)
    sp_g, nz_g = _scatter(nx, 1, rows, np.zeros(len(rows), int), cs.vertcat(*g_vals))
    grad = cost_scale * (lin.objective_weight * cs.MX(sp_g, nz_g) + cs.DM(c_lin))
    return {
        "f": cs.Function("nlp_f", [X], [f]),
        "g": cs.Function("nlp_g", [X], [g]),
        "objective": cs.Function("objective", [X], [objective]),
        "cost": cs.Function("cost", [X], [cost]),
        "grad_f": cs.Function("grad_f", [X, P], [f, cs.densify(grad)]),
        "jac_g": cs.Function("jac_g", [X, P], [g, cs.MX(sp_j, nz_j)]),
        "hess_lag": cs.Function("hess_lag", [X, P, lam_f, lam_g], [cs.MX(sp_h, nz_h)]),
    }


# --------------------------------------------------------------------------- cache
def cache_dir() -> Path:
    """Return the cache directory: $TWISTWALK_CACHE_DIR, else the user cache dir."""
    env = os.environ.get(CACHE_ENV)
    if env:
        return Path(env)
    try:
        import platformdirs
    except ImportError:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        return Path(base) / "twistwalk"
    return Path(platformdirs.user_cache_dir("twistwalk"))


def compiler() -> str | None:
    """Path of the C compiler ($CC, gcc or cc), or None (none found, or TWISTWALK_NO_COMPILER=1)."""
    if os.environ.get(NO_COMPILER_ENV, "") not in ("", "0"):
        return None
    for name in (os.environ.get("CC"), "gcc", "cc"):
        if name and (path := shutil.which(name)):
            return path
    return None


def cache_key(parts: dict[str, Any]) -> str:
    """SHA-256 of the JSON of ``parts`` (sorted keys): the name of a cache entry."""
    text = json.dumps(parts, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _atomic_write(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _compile(functions: Sequence[cs.Function], workdir: Path, cc: str) -> Callable[[], list[Path]]:
    """Start compiling one C file and one shared library per function; return the waiter.

    The largest function is generated and handed to the compiler first, so
    that the compilers run while the rest is generated (and while the caller
    works, until it calls the waiter, which returns the libraries in order).
    """
    jobs = {}
    for fn in sorted(functions, key=lambda f: -f.n_instructions()):
        cg = cs.CodeGenerator(f"{fn.name()}.c", {"with_header": False})
        cg.add(fn)
        cg.generate(str(workdir) + os.sep)
        so = workdir / f"{fn.name()}.so"
        cmd = [cc, *COMPILE_FLAGS, str(workdir / f"{fn.name()}.c"), "-o", str(so), "-lm"]
        jobs[fn.name()] = (so, subprocess.Popen(cmd, stderr=subprocess.PIPE))

    def wait() -> list[Path]:
        failed = []
        for so, proc in jobs.values():
            _, err = proc.communicate()
            if proc.returncode != 0:
                failed.append(f"{so.with_suffix('.c').name}: {err.decode().strip()[-300:]}")
        if failed:
            raise OSError(f"{cc} failed on " + "; ".join(failed))
        return [jobs[fn.name()][0] for fn in functions]

    return wait


def derive_from(val: cs.Function) -> dict[str, cs.Function]:
    """Derive the four block functions of :class:`Family` from its (SX) value function."""
    x, w = cs.SX.sym("x", val.size1_in(0)), cs.SX.sym("w", val.size1_in(1))
    y, c, c_J = val(x, w)
    name = val.name().removesuffix("_val")
    return derive(name, x, w, y, c, c_J)


def _load(
    entry: Path, manifest: dict[str, Any], compiled: dict[str, Sequence[str]]
) -> dict[str, dict[str, cs.Function]]:
    """Load the values, derive what is not compiled, load what is."""
    out: dict[str, dict[str, cs.Function]] = {}
    for fam, info in manifest["families"].items():
        val = cs.Function.load(str(entry / info["val"]["file"]))
        # derive only what is not loaded compiled (the point's jac, grad and hess all are:
        # deriving them anyway took 0.06 s of a warm `twistwalk optimize`)
        derive = info["derived"] and not set(KINDS[1:]) <= set(compiled.get(fam, ()))
        out[fam] = derive_from(val) if derive else {"val": val}
        for kind in compiled.get(fam, ()):
            lib = info[kind]
            out[fam][kind] = cs.external(lib["function"], str(entry / lib["file"]))
    return out


def _valid(entry: Path, key: str, compiled: dict[str, Sequence[str]]) -> dict[str, Any] | None:
    """Return the manifest of a complete, intact entry (with the wanted libraries), or None."""
    try:
        manifest = json.loads((entry / "manifest.json").read_text())
        if manifest.get("key") != key:
            return None
        for fam, info in manifest["families"].items():
            for kind in ("val", *compiled.get(fam, ())):
                if _sha256(entry / info[kind]["file"]) != info[kind]["sha256"]:
                    return None
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    return manifest


# Long only by its docstring (35 of its 83 lines); the miss path is one sequence: build,
# save, compile while `meanwhile` runs, store, then write the manifest last.
def load_or_build(
    key_parts: dict[str, Any],
    build: Callable[[], dict[str, cs.Function]],
    derived: Sequence[str],
    compiled: dict[str, Sequence[str]],
    meanwhile: Callable[[], Any] | None = None,
) -> tuple[dict[str, dict[str, cs.Function]], str]:
    """Load the block functions of a cache entry, building (and compiling) them on a miss.

    The entry holds the value functions (saved SX) and the compiled libraries;
    the derivatives that are not compiled are derived again from the values
    when loaded (faster than loading them: the boundary's Hessian has 200k
    operations).

    Parameters
    ----------
    key_parts : dict
        Everything the functions depend on (hashed with the compiler and flags).
    build : callable
        Returns ``{family: value function}`` (called on a miss only).
    derived : sequence of str
        The families that need their derivatives (:func:`derive_from`).
    compiled : dict
        ``{family: kinds}`` to compile to C and load compiled, when a compiler
        is found (if it fails, one line says so and the SX functions are used).
    meanwhile : callable, optional
        Called once, while the compilers run (on a miss) or after loading.

    Returns
    -------
    functions : dict
        ``{family: {kind: Function}}``: external (compiled) or SX functions.
    how : str
        ``"cache"`` (hit), ``"built+compiled"``, ``"built"`` (no compiler).
    """
    cc = compiler()
    if cc is None:
        compiled = {}
    parts = {**key_parts, "compiler": cc, "flags": list(COMPILE_FLAGS)}
    key = cache_key(parts)
    entry = cache_dir() / "gaitopt" / key
    manifest = _valid(entry, key, compiled)
    if manifest is not None:
        functions = _load(entry, manifest, compiled)
        if meanwhile is not None:
            meanwhile()
        return functions, "cache"
    if cc is None:
        _say_once(
            "twistwalk: no C compiler found (gcc/cc); the gait NLP runs in CasADi's VM (slower)"
        )
    vals = build()
    try:
        entry.mkdir(parents=True, exist_ok=True)
    except OSError:  # an unwritable cache: build in a private directory, cache nothing
        _say_once(f"twistwalk: cannot write the cache {cache_dir()}; set {CACHE_ENV}")
        entry = Path(tempfile.mkdtemp(prefix="twistwalk-gaitopt-"))
    manifest = {"key": key, "parts": parts, "families": {}}
    functions: dict[str, dict[str, cs.Function]] = {}
    with tempfile.TemporaryDirectory(dir=entry.parent, prefix=".build-") as tmp:
        work = Path(tmp)
        to_compile = []
        for fam, val in vals.items():
            functions[fam] = derive_from(val) if fam in derived else {"val": val}
            manifest["families"][fam] = {"derived": fam in derived}
            val.save(str(work / f"{fam}_val.casadi"))
            _store(entry, work / f"{fam}_val.casadi", manifest, fam, "val", val.name())
            to_compile += [(fam, kind, functions[fam][kind]) for kind in compiled.get(fam, ())]
        if to_compile:
            _say_once("twistwalk: compiling the gait NLP (first run for these options, a few s)...")
            wait = _compile([f for _, _, f in to_compile], work, cc)
        if meanwhile is not None:
            meanwhile()
        try:
            libs = wait() if to_compile else []
        except OSError as err:  # keep the SX functions (CasADi's VM)
            _say_once(f"twistwalk: {err}; the gait NLP runs in CasADi's VM (slower)")
            to_compile, libs = [], []
        for (fam, kind, fn), so in zip(to_compile, libs, strict=True):
            _store(entry, so, manifest, fam, kind, fn.name())
            functions[fam][kind] = cs.external(fn.name(), str(entry / so.name))
        _atomic_write(entry / "manifest.json", json.dumps(manifest, indent=1).encode())
    return functions, "built+compiled" if to_compile else "built"


def _store(entry: Path, src: Path, manifest: dict, fam: str, kind: str, function: str) -> None:
    """Copy one file into the entry (atomically) and record it with its SHA-256."""
    data = src.read_bytes()
    _atomic_write(entry / src.name, data)
    manifest["families"][fam][kind] = {
        "file": src.name,
        "function": function,
        "sha256": hashlib.sha256(data).hexdigest(),
    }


__all__ = [
    "CACHE_ENV",
    "COMPILE_FLAGS",
    "KINDS",
    "Linear",
    "MAP_MODE",
    "NO_COMPILER_ENV",
    "Family",
    "Source",
    "cache_dir",
    "cache_key",
    "compiler",
    "derive",
    "derive_from",
    "load_or_build",
    "nlp_functions",
]
