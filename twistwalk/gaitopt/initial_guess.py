"""Initial guesses of the gait problem.

The default guess (:func:`initial_guess`, ``kind="default"``) is a plain,
upright walking motion built from two double-support postures, without any
knowledge of the optimum:

1. the landing posture at t = T, solved by inverse kinematics
   (:func:`double_support_posture`): both feet flat, the swing ankle one step
   length ahead of the stance ankle, the torso upright (0 rad), both knees
   bent by 0.2 rad;
2. the lift-off posture at t = 0, the same posture with the legs relabelled
   (the rear foot is the swing foot);
3. between them, a linear interpolation of the joint angles in time (constant
   joint velocities, zero accelerations: the robot walks through at about the
   gait's speed), plus a swing arc: the swing knee bends by an extra
   ``0.6 sin(π s)`` rad (s = t/T), the swing hip by half of it forward, and
   the swing ankle keeps the swing foot parallel to the ground (the foot's
   pitch, sum(q), is 0 all along);
4. velocities and accelerations are the exact time derivatives of that motion.

It violates the ZMP, impact and periodicity constraints; IPOPT takes it from
there without any tuning (about 45 iterations with the default options; the
same optimum from all three kinds and from random perturbations, see
``benchmarks/bench_gaitopt.py``).

``kind="straight"`` is the upright, straight-legged guess of the trade-off
study (knees straight, no arc) and ``kind="crouched"`` a deep-knee one (knees
bent by 1.4 rad, hip at 0.65 m).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as cs
import numpy as np

from twistwalk.errors import InfeasibleGaitError, ParameterError
from twistwalk.model.conventions import relabel, root_pitch
from twistwalk.robots.declarations import BIPED7

#: Kinds of :func:`initial_guess`.
GUESS_KINDS: tuple[str, ...] = ("default", "straight", "crouched")

_KIND_PARAMETERS = {
    # stance knee flex, swing knee flex, torso, swing arc (rad)
    "default": (0.2, 0.2, 0.0, 0.6),
    "straight": (0.0, 0.0, 0.0, 0.0),
    "crouched": (1.4, 1.4, 0.0, 0.6),
}


@dataclass(frozen=True, eq=False)
class InitialGuess:
    """Values of the decision variables at the 2N+1 collocation points.

    Attributes
    ----------
    t_s : np.ndarray
        Times of knots and midpoints, shape (2N+1,): point 2k is knot k, 2k+1
        the midpoint of interval k.
    q, v, a : np.ndarray
        Stance coordinates, rates and accelerations, shape (2N+1, 6).
    kind : str
        How the guess was made.
    """

    t_s: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    kind: str = "default"

    def perturbed(
        self,
        seed: int,
        q_scale_rad: float = 0.05,
        v_scale_rad_s: float = 0.3,
        a_scale_rad_s2: float = 3.0,
    ) -> InitialGuess:
        """Return a copy with independent uniform noise on every value (seeded, reproducible).

        Each q, v, a entry gets ``U(-scale, scale)`` noise with the given scales.
        """
        rng = np.random.default_rng(seed)
        shape = self.q.shape
        return InitialGuess(
            t_s=self.t_s.copy(),
            q=self.q + rng.uniform(-q_scale_rad, q_scale_rad, shape),
            v=self.v + rng.uniform(-v_scale_rad_s, v_scale_rad_s, shape),
            a=self.a + rng.uniform(-a_scale_rad_s2, a_scale_rad_s2, shape),
            kind=f"{self.kind}+noise(seed={seed})",
        )


#: The knees' stance coordinates (stance, swing): the posture fixes their flexion.
_KNEES = (BIPED7.stance_index("stance", "knee"), BIPED7.stance_index("swing", "knee"))
#: Unknowns of the double-support inverse kinematics among the stance coordinates
#: (the others: (0, 2, 3, 5), the ankles and the hips).
_IK_UNKNOWNS = tuple(i for i in range(len(BIPED7.stance_coordinates)) if i not in _KNEES)
#: Row of the torso pitch's derivative with respect to the unknowns.
_IK_TORSO_ROW = [1.0 if i in BIPED7.root_pitch_indices else 0.0 for i in _IK_UNKNOWNS]
#: Newton (CasADi ``rootfinder``) tolerances on the residual and on the step, as tight as
#: scipy's ``least_squares(xtol=ftol=gtol=1e-15)`` that it replaced (issue 21: scipy.optimize
#: alone took 0.55 s of ``twistwalk optimize``'s start-up).
_IK_NEWTON = {"abstol": 1e-15, "abstolStep": 1e-15, "max_iter": 50, "error_on_fail": False}


class _PostureResidual(cs.Callback):
    """The 4 residuals of :func:`double_support_posture`, evaluated by Pinocchio, as a Function.

    ``evaluate(x) -> (r, J)`` gives the residuals and their exact Jacobian (from
    Pinocchio's frame Jacobian); with ``jacobian=True`` the Function is that Jacobian
    (inputs x and the nominal r, CasADi's signature), else the residual, whose
    Jacobian CasADi takes from its twin.
    """

    def __init__(self, evaluate, jacobian: bool = False) -> None:
        cs.Callback.__init__(self)
        self.evaluate, self.jacobian = evaluate, jacobian
        self._twin: _PostureResidual | None = None  # kept alive while CasADi uses it
        self.construct("posture_jacobian" if jacobian else "posture_residual", {})

    def get_n_in(self) -> int:
        return 2 if self.jacobian else 1

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i: int) -> cs.Sparsity:
        return cs.Sparsity.dense(4, 1)

    def get_sparsity_out(self, i: int) -> cs.Sparsity:
        return cs.Sparsity.dense(4, 4 if self.jacobian else 1)

    def eval(self, arg):
        return [self.evaluate(np.asarray(arg[0], dtype=float).ravel())[int(self.jacobian)]]

    def has_jacobian(self) -> bool:
        return not self.jacobian

    def get_jacobian(self, name, inames, onames, opts):
        self._twin = _PostureResidual(self.evaluate, jacobian=True)
        return self._twin


def _closest_posture(evaluate, x0: np.ndarray) -> np.ndarray:
    """Least-squares unknowns when Newton finds no root: scipy's trust-region reflective.

    Imported here, off the path of a reachable posture (scipy.optimize costs 0.55 s
    of start-up). CasADi's IPOPT with the Gauss-Newton Hessian was tried and rejected:
    the least-squares posture of an unreachable step has a singular Jacobian (legs
    stretched), where it stopped short of scipy's minimum (cost up to 1.04x) and once
    on another branch (cost 5.4 against 0.005, straight legs, 1.7 m step).
    """
    from scipy.optimize import least_squares

    sol = least_squares(lambda x: evaluate(x)[0], x0, xtol=1e-15, ftol=1e-15, gtol=1e-15)
    return sol.x


def _posture_equations(biped, step_length_m, torso_rad, flex_rad, stance):
    """``full(x)``: the six coordinates of the unknowns; ``evaluate(x) -> (r, ∂r/∂x)``."""
    depth = biped.sole_depth_m
    stance_flex, swing_flex = flex_rad

    def full(x: np.ndarray) -> np.ndarray:
        q = np.empty(len(BIPED7.stance_coordinates))
        q[list(_IK_UNKNOWNS)] = x
        q[_KNEES[0]], q[_KNEES[1]] = -stance_flex, swing_flex  # flexion: -q on the stance leg
        return q

    def evaluate(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = full(x)
        ankle = biped.stance_kinematics(q, None, stance)[biped.robot.points.swing_foot]
        r = np.array(
            [
                ankle.position_m[0] - step_length_m,
                ankle.position_m[1] - depth,
                q.sum(),
                root_pitch(q) - torso_rad,
            ]
        )
        J = np.vstack([ankle.jacobian[:, _IK_UNKNOWNS], np.ones(len(x)), _IK_TORSO_ROW])
        return r, J

    return full, evaluate


def double_support_posture(
    biped,
    step_length_m: float,
    torso_rad: float = 0.0,
    stance_knee_flex_rad: float = 0.2,
    swing_knee_flex_rad: float = 0.2,
    stance: str = "left",
    strict: bool = True,
) -> np.ndarray:
    """Stance coordinates with both feet flat and the swing ankle ``step_length_m`` ahead.

    Solves the inverse kinematics for the stance ankle, stance hip, swing hip and
    swing ankle angles given the torso pitch and the two knee flexions (both
    positive for a human-like bend: stance q2 = -flex, swing q5 = +flex): Newton's
    method (CasADi's ``rootfinder``) on the four residuals evaluated by Pinocchio,
    with their exact Jacobian; when it finds no root, the least-squares posture
    (scipy's ``least_squares``, imported only then).

    Parameters
    ----------
    biped : Biped
        The robot.
    step_length_m : float
        Horizontal distance from the stance ankle to the swing ankle.
    torso_rad : float
        Torso pitch q1 + q2 + q3.
    stance_knee_flex_rad, swing_knee_flex_rad : float
        Knee flexions.
    stance : {'left', 'right'}
        The stance leg.
    strict : bool
        If False, return the least-squares posture when no exact one exists
        (the closest the legs get), instead of raising.

    Raises
    ------
    InfeasibleGaitError
        If ``strict`` and no such posture exists (e.g. a step longer than the legs reach).
    """
    if not np.isfinite(step_length_m):
        raise ParameterError(f"step_length_m={step_length_m!r} must be finite")
    flex = (stance_knee_flex_rad, swing_knee_flex_rad)
    full, evaluate = _posture_equations(biped, step_length_m, torso_rad, flex, stance)
    half = float(np.arcsin(np.clip(step_length_m / 1.6, -1.0, 1.0)))
    x0 = np.array([half, torso_rad - half + stance_knee_flex_rad, -half, half])
    residual = _PostureResidual(evaluate)
    newton = cs.rootfinder("posture", "newton", residual, _IK_NEWTON)
    x = np.asarray(newton(x0), dtype=float).ravel()
    err = float(np.max(np.abs(evaluate(x)[0])))
    if not (newton.stats()["success"] and err <= 1e-9):
        x = _closest_posture(evaluate, x0)
        err = float(np.max(np.abs(evaluate(x)[0])))
    if strict and err > 1e-9:
        raise InfeasibleGaitError(
            f"no double-support posture with step_length_m={step_length_m} "
            f"(stance knee {stance_knee_flex_rad} rad, swing knee {swing_knee_flex_rad} rad, "
            f"torso {torso_rad} rad): closest residual {err:.3g}",
            status="inverse kinematics failed",
            violated="landing (foot placement)",
        )
    return full(x)


def initial_guess(biped, options, kind: str = "default") -> InitialGuess:
    """Build the documented initial guess of the gait problem (module docstring).

    Parameters
    ----------
    biped : Biped
        The robot.
    options : GaitOptions
        The problem (step length, step time, number of intervals).
    kind : {'default', 'straight', 'crouched'}
        Which guess.
    """
    if kind not in GUESS_KINDS:
        raise ParameterError(
            f"kind={kind!r} is not an initial guess; expected one of {GUESS_KINDS}"
        )
    stance_flex, swing_flex, torso, arc = _KIND_PARAMETERS[kind]
    T = options.step_time_s
    n = 2 * options.intervals + 1
    t = np.linspace(0.0, T, n)
    q_land = double_support_posture(
        biped, options.step_length_m, torso, stance_flex, swing_flex, "left", strict=False
    )
    q_lift = relabel(q_land)
    s = t / T
    w, dw, ddw = s, np.ones_like(s), np.zeros_like(s)
    dq = q_land - q_lift
    q = q_lift[None, :] + w[:, None] * dq[None, :]
    v = (dw / T)[:, None] * dq[None, :]
    a = (ddw / T**2)[:, None] * dq[None, :]
    # swing arc: knee +b, hip +b/2, ankle keeps the swing foot at the interpolated pitch
    b = arc * np.sin(np.pi * s)
    db = arc * np.pi / T * np.cos(np.pi * s)
    ddb = -arc * (np.pi / T) ** 2 * np.sin(np.pi * s)
    shape = np.array([0.0, 0.0, 0.0, 0.5, 1.0, -1.5])
    q = q + b[:, None] * shape[None, :]
    v = v + db[:, None] * shape[None, :]
    a = a + ddb[:, None] * shape[None, :]
    return InitialGuess(t_s=t, q=q, v=v, a=a, kind=kind)
