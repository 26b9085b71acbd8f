"""Everything the controller and the simulator need of RABBIT's stance model, in one call.

One compiled CasADi function of ``(q_s, v_s)`` (built from
:attr:`twistwalk.hzd.model.RabbitModel.stance`) returns the mass matrix ``M``, the vector
``h = C v + G``, the hip and centre-of-mass Jacobians with their velocity products
``dJ/dt v``, and the swing foot's position and velocity. The stance dynamics with a force
``F_push`` (world x, z) at the hip read::

    M a + h = B u + J_hip^T F_push

and the ground reaction on the stance foot follows from Newton's law for the whole robot,
``F_ground = m (J_com a + dJ_com v) + m g e_z - F_push``; ``tests/hzd/test_control.py`` checks
both against Pinocchio's floating dynamics. ``C v`` is taken as the directional derivative
``(dM/dq v) v - 1/2 d(v^T M v)/dq`` of the model's ``M`` (half the operations of the model's
full Jacobian of ``M v``; the same terms to rounding).

:meth:`StanceModel.period` integrates a whole control period (the RK4 steps and the forward
terms after each) in one compiled call, the operations of :func:`rk4_reference` bit for bit.
Compiled functions are kept per user on disk and per process (:func:`_jit_compiled`).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import stat
import subprocess
import tempfile
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from twistwalk.errors import ShapeError
from twistwalk.hzd.model import GRAVITY_M_S2, INPUT_MATRIX, RabbitModel


@dataclass(frozen=True)
class StanceTerms:
    """The stance model's terms at one state (stance foot at the origin).

    Attributes
    ----------
    M : numpy.ndarray
        5 x 5 mass matrix.
    h : numpy.ndarray
        ``C(q, v) v + G(q)`` (5).
    J_hip, J_com : numpy.ndarray
        2 x 5 Jacobians of the hip and of the centre of mass (x, z).
    dJv_hip, dJv_com : numpy.ndarray
        ``dJ/dt v`` of each (2).
    p_swing_m, v_swing_m_s : numpy.ndarray
        Swing-foot position and velocity (x, z) relative to the stance foot.
    p_hip_m : numpy.ndarray
        Hip position (x, z) relative to the stance foot.
    mass_kg : float
        Total mass.
    """

    M: np.ndarray
    h: np.ndarray
    J_hip: np.ndarray
    dJv_hip: np.ndarray
    J_com: np.ndarray
    dJv_com: np.ndarray
    p_swing_m: np.ndarray
    v_swing_m_s: np.ndarray
    p_hip_m: np.ndarray
    mass_kg: float

    def acceleration(self, torque_n_m, push_n=None) -> np.ndarray:
        """Return ``a = M^-1 (B u - h + J_hip^T F_push)``."""
        rhs = INPUT_MATRIX @ np.asarray(torque_n_m, dtype=float) - self.h
        if push_n is not None:
            rhs = rhs + self.J_hip.T @ np.asarray(push_n, dtype=float)
        return np.linalg.solve(self.M, rhs)

    def reaction(self, a, push_n=None) -> np.ndarray:
        """Return the ground reaction (F_x, F_z) on the stance foot at the acceleration ``a``."""
        f = self.mass_kg * (self.J_com @ a + self.dJv_com + np.array([0.0, GRAVITY_M_S2]))
        if push_n is not None:
            f = f - np.asarray(push_n, dtype=float)
        return f


#: Compiled functions of this process, by name and expression graph (a new StanceModel of
#: the same robot reuses them; each _Buffered keeps its own buffers).
_JIT_FUNCTIONS: dict[str, ca.Function] = {}
#: gcc's flags for the compiled functions (no contraction into fused multiply-adds, so that
#: the rounding does not depend on the instructions of the machine's architecture).
_CFLAGS = ("-O2", "-ffp-contract=off", "-fPIC", "-shared")


def _cache_dir() -> str | None:
    """Return the user's directory of compiled functions (mode 0700); None if not safe."""
    path = os.path.join(tempfile.gettempdir(), f"twistwalk_jit_{os.getuid()}")
    os.makedirs(path, mode=0o700, exist_ok=True)
    st = os.lstat(path)
    if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.getuid() or st.st_mode & 0o077:
        return None  # not ours, or open to others: do not load shared objects from it
    return path


def _compile(fn: ca.Function, key: str, directory: str) -> str:
    """Generate ``fn``'s C code and compile it to a shared object; return the object's path."""
    so = os.path.join(directory, f"{fn.name()}_{key[:24]}.so")
    if not os.path.exists(so):
        tag = f"{fn.name()}_{key[:24]}_{os.getpid()}"
        gen = ca.CodeGenerator(f"{tag}.c", {"with_header": False})
        gen.add(fn)
        gen.generate(directory + os.sep)
        c_file, tmp_so = os.path.join(directory, f"{tag}.c"), os.path.join(directory, f"{tag}.so")
        try:
            subprocess.run(["gcc", *_CFLAGS, c_file, "-o", tmp_so, "-lm"], check=True,
                           capture_output=True)  # fmt: skip
            os.replace(tmp_so, so)  # atomic: a concurrent process sees all or nothing
        finally:
            for f in (c_file, tmp_so):
                if os.path.exists(f):
                    os.remove(f)
    return so


def _jit_compiled(fn: ca.Function) -> ca.Function | None:
    """Return ``fn`` compiled with gcc, or None without a working compiler.

    The shared object is kept in :func:`_cache_dir` under the hash of the function's
    expression graph, CasADi's version and the flags, so a later process loads it instead
    of compiling again (about a second per function); within a process the loaded
    function is reused. The code is CasADi's code generation, the same as its JIT's.
    """
    raw = fn.serialize() + ca.__version__ + " ".join(_CFLAGS)
    key = fn.name() + ":" + hashlib.sha256(raw.encode()).hexdigest()
    if key not in _JIT_FUNCTIONS:
        directory = _cache_dir()
        if directory is None:
            return None
        try:
            so = _compile(fn, key.split(":")[1], directory)
            _JIT_FUNCTIONS[key] = ca.external(fn.name(), so)
        except (RuntimeError, OSError, subprocess.CalledProcessError):
            return None  # no working C compiler: keep the virtual machine
    return _JIT_FUNCTIONS[key]


class _Buffered:
    """A CasADi function of vector inputs and one vector output, called through its buffer.

    ``Function.buffer()`` skips CasADi's argument conversion: with a JIT-compiled function
    a call costs about a microsecond instead of tens. The function may be an SX or an MX
    one (an MX function calling SX functions is generated with each of them once).
    """

    def __init__(self, fn: ca.Function, jit: bool) -> None:
        self.jit = False
        if jit and shutil.which("gcc") is not None:
            compiled = _jit_compiled(fn)
            if compiled is not None:
                fn, self.jit = compiled, True
        self.fn = fn
        self.args = [np.zeros(fn.numel_in(i)) for i in range(fn.n_in())]
        self.out = np.zeros(fn.numel_out(0))
        self._buf, self._eval = fn.buffer()
        for i, a in enumerate(self.args):
            self._buf.set_arg(i, memoryview(a))
        self._buf.set_res(0, memoryview(self.out))

    def __call__(self, *args) -> np.ndarray:
        for dst, src in zip(self.args, args, strict=True):
            dst[:] = src
        self._eval()
        return self.out.copy()


class StanceModel:
    """Compiled stance terms of RABBIT.

    Parameters
    ----------
    model : RabbitModel
        The robot.
    jit : bool
        Compile the functions with the system's C compiler (``gcc``) when there is one
        (about 1 s per function, once: the shared objects are kept per user in the
        temporary directory; calls then cost about a microsecond).
    """

    def __init__(self, model: RabbitModel, jit: bool = True) -> None:
        self.model = model
        self.mass_kg = model.mass_kg
        self._jit = bool(jit)
        self._periods: dict[int, _Buffered] = {}

    @cached_property
    def function(self) -> ca.Function:
        """``(q, v) -> (M, h, J_hip, dJv_hip, J_com, dJv_com, p_swing, v_swing, p_hip)``."""
        q, v = ca.SX.sym("q", 5), ca.SX.sym("v", 5)
        M, _, G, p_sw, J_sw, com, J_com, p_hip = self.model.stance(q, v)
        # C(q, v) v = (dM/dq v) v - 1/2 d(v^T M v)/dq, with the directional derivative
        # instead of the model's full Jacobian of M v: the same terms, half the operations
        Cv = ca.jtimes(M @ v, q, v) - 0.5 * ca.gradient(v.T @ M @ v, q)
        J_hip = ca.jacobian(p_hip, q)
        out = [
            M,
            Cv + G,
            J_hip,
            ca.jacobian(J_hip @ v, q) @ v,
            J_com,
            ca.jacobian(J_com @ v, q) @ v,
            p_sw,
            J_sw @ v,
            p_hip,
        ]
        return ca.Function("rabbit_stance_terms", [q, v], out)

    @cached_property
    def _terms(self) -> _Buffered:
        q, v = ca.SX.sym("q", 5), ca.SX.sym("v", 5)
        flat = ca.vertcat(*[ca.vec(ca.densify(o)) for o in self.function(q, v)])
        return _Buffered(ca.Function("rabbit_terms_flat", [q, v], [flat]), self._jit)

    @cached_property
    def forward_function(self) -> ca.Function:
        """``(x, u, F_push) -> (dx/dt, F_ground, p_swing, v_swing, p_hip)`` (18), not compiled."""
        x, u, f = ca.SX.sym("x", 10), ca.SX.sym("u", 4), ca.SX.sym("f", 2)
        q, v = x[:5], x[5:]
        M, h, J_hip, _, J_com, dJv_com, p_sw, v_sw, p_hip = self.function(q, v)
        a = ca.solve(M, ca.DM(INPUT_MATRIX) @ u - h + J_hip.T @ f)
        reaction = self.mass_kg * (J_com @ a + dJv_com + ca.DM([0.0, GRAVITY_M_S2])) - f
        flat = ca.densify(ca.vertcat(v, a, reaction, p_sw, v_sw, p_hip))
        return ca.Function("rabbit_forward", [x, u, f], [flat])

    @cached_property
    def _forward(self) -> _Buffered:
        return _Buffered(self.forward_function, self._jit)

    @cached_property
    def _rk4_function(self) -> ca.Function:
        """``(x, u, F_push, dt) -> (x_next, forward(x_next, u, F_push))``: one RK4 step.

        The arithmetic of :func:`rk4_reference` (the same operations in the same order),
        for :meth:`period` (not compiled alone).
        """
        fw = self.forward_function
        x, u, f, dt = ca.MX.sym("x", 10), ca.MX.sym("u", 4), ca.MX.sym("f", 2), ca.MX.sym("dt")
        k1 = fw(x, u, f)[:10]
        k2 = fw(x + (0.5 * dt) * k1, u, f)[:10]
        k3 = fw(x + (0.5 * dt) * k2, u, f)[:10]
        k4 = fw(x + dt * k3, u, f)[:10]
        x_next = x + (dt / 6.0) * (((k1 + 2 * k2) + 2 * k3) + k4)
        out = ca.vertcat(x_next, fw(x_next, u, f))
        return ca.Function("rabbit_rk4", [x, u, f, dt], [out])

    def period(self, substeps: int) -> _Buffered:
        """Return the compiled control period: ``substeps`` RK4 steps in one call (cached).

        Inputs ``(x, u, F_int, F_check, dt)``: ``F_int`` (2 x substeps, column-major) the hip
        force held over each RK4 step, ``F_check`` (2 x (substeps + 1)) the force at the
        period's start and at each step's end, where the forward terms are evaluated, ``dt``
        (substeps) the length of each RK4 step.
        Output: ``forward(x, u, F_check[:, 0])`` (18), then per step ``k`` the state after it
        (10) and ``forward(x_k, u, F_check[:, k])`` (18).
        """
        n = int(substeps)
        cache = self._periods
        if n not in cache:
            rk4, fw = self._rk4_function, self.forward_function
            x, u, dt = ca.MX.sym("x", 10), ca.MX.sym("u", 4), ca.MX.sym("dt", n)
            f_int, f_chk = ca.MX.sym("f_int", 2, n), ca.MX.sym("f_check", 2, n + 1)
            outs, xk = [fw(x, u, f_chk[:, 0])], x
            for k in range(n):
                xk = rk4(xk, u, f_int[:, k], dt[k])[:10]
                outs += [xk, fw(xk, u, f_chk[:, k + 1])]
            fn = ca.Function(f"rabbit_period_{n}", [x, u, f_int, f_chk, dt], [ca.vertcat(*outs)])
            cache[n] = _Buffered(fn, self._jit)
        return cache[n]

    def forward(self, x, torque_n_m, push_n) -> np.ndarray:
        """``(dx/dt (10), F_ground (2), p_swing (2), v_swing (2), p_hip (2))`` at ``x = (q, v)``.

        No checks (the simulator's inner loop); ``push_n`` is the hip force (x, z).
        """
        return self._forward(x, torque_n_m, push_n)

    def terms(self, q, v) -> StanceTerms:
        """Evaluate the terms at ``(q, v)``.

        Raises
        ------
        ShapeError
            If ``q`` or ``v`` is not 5 finite numbers.
        """
        q = np.asarray(q, dtype=float).reshape(-1)
        v = np.asarray(v, dtype=float).reshape(-1)
        if q.shape != (5,) or v.shape != (5,) or not np.all(np.isfinite(np.r_[q, v])):
            raise ShapeError(f"stance state must be 5 + 5 finite numbers, got {q.shape}, {v.shape}")
        r = self._terms(q, v)
        # column-major blocks, in the order of ``function``'s outputs
        M = r[:25].reshape(5, 5, order="F")
        k = 25
        blocks = {}
        for name, n in (
            ("h", 5),
            ("J_hip", 10),
            ("dJv_hip", 2),
            ("J_com", 10),
            ("dJv_com", 2),
            ("p_swing_m", 2),
            ("v_swing_m_s", 2),
            ("p_hip_m", 2),
        ):
            blocks[name] = r[k : k + n]
            k += n
        for name in ("J_hip", "J_com"):
            blocks[name] = blocks[name].reshape(2, 5, order="F")
        return StanceTerms(M=M, mass_kg=self.mass_kg, **blocks)


def rk4_reference(forward, x, torque_n_m, push_n, dt_s: float) -> np.ndarray:
    """One classical RK4 step in numpy over ``forward`` (the Python reference of :meth:`rk4`)."""
    k1 = forward(x, torque_n_m, push_n)[:10]
    k2 = forward(x + 0.5 * dt_s * k1, torque_n_m, push_n)[:10]
    k3 = forward(x + 0.5 * dt_s * k2, torque_n_m, push_n)[:10]
    k4 = forward(x + dt_s * k3, torque_n_m, push_n)[:10]
    return x + dt_s / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
