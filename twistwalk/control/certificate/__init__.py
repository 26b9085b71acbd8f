r"""Settling-time certificate of the twisting law for the error dynamics (1).

Scalar dynamics (one joint after the pre-feedback (9)):

.. math::

    \dot e_1 = e_2, \qquad \dot e_2 = u + w, \qquad |w| \le N, \qquad
    u = -\mu_1\operatorname{sign}(e_2) - \mu_2\operatorname{sign}(e_1),

with the conditions :math:`\mu_1 > N` and :math:`\mu_2 > \mu_1 + N` (the
classical twisting conditions; both are also implied by the tuning rules (3)).
The module gives

* :func:`worst_case_settling_time`: the exact supremum, over every measurable
  disturbance with :math:`|w| \le N`, of the time to reach the origin from a
  given state (closed form, derived below) -- a rigorous, attained bound;
* :func:`settling_time_bound`: its maximum over the disk
  :math:`|(e_1, e_2)| \le r_0`;
* :func:`layer_time_bound` / :func:`layer_time_bound_disk`: a rigorous bound of
  the time after which the trajectory stays in the layer
  :math:`\Omega_\varepsilon = \{(e_1^2+e_2^2)/2 \le \varepsilon\}`;
* :func:`simulate_events`: an exact event-driven simulation (no step size);
* :func:`monte_carlo`: a seeded, vectorised Monte-Carlo check;
* :func:`certify`: the :class:`Certificate` report;
* :func:`certified_gains`: gains whose rigorous bound meets :math:`T^d`.

Derivation of the bound

Modules of the package (everything is re-exported here):

* :mod:`.constants`: :class:`TwistingConstants`, :func:`twisting_constants`;
* :mod:`.closed_form`: the value function and its per-state bounds;
* :mod:`.disk`: :class:`DiskBound`, the maxima over the r0 disk;
* :mod:`.events`: :func:`simulate_events`, one class per disturbance policy;
* :mod:`.montecarlo`: :class:`MonteCarloResult`, :func:`monte_carlo`;
* :mod:`.certificate`: :class:`Certificate`, :func:`certify`;
* :mod:`.report`: the verdict sentences and the summary table;
* :mod:`.search`: :class:`CertifiedGains`, :func:`certified_gains`.

Geometry of the orbits
-----------------------
Accelerations. With the conditions above, :math:`\ddot e_1 = u + w` has the
sign of :math:`-e_1` wherever :math:`e_1 \ne 0` (also on the axis
:math:`e_2 = 0` in Filippov's sense, because :math:`\mu_2 > \mu_1 + N`), and
:math:`\dot e_1 = e_2 \ne 0` on the rest of the :math:`e_2` axis, so
trajectories turn clockwise around the origin, crossing both axes
transversally: no sliding off the origin. In a quadrant where the state moves
away from the origin (:math:`e_1 e_2 > 0`, "away") the magnitude of the
acceleration lies in :math:`[a_1, A_1] = [\mu_1+\mu_2-N,\ \mu_1+\mu_2+N]`; where
it returns (:math:`e_1 e_2 < 0`) in :math:`[b_-, b_+] = [\mu_2-\mu_1-N,\
\mu_2-\mu_1+N]`, with :math:`b_- > 0`.

Half-turns. Take :math:`e_1 \ge 0` (the other half plane is the mirror image:
the system is odd under :math:`(e, w) \mapsto (-e, -w)`). Start on the
:math:`e_2` axis at :math:`(0, v)`, :math:`v > 0`. Parametrise the away arc by
:math:`s = e_2` (strictly monotone): with :math:`\alpha(s) = |\ddot e_1| \in
[a_1, A_1]`, it lasts :math:`\int_0^v ds/\alpha` and reaches the peak
:math:`X = \int_0^v s\,ds/\alpha`. Parametrise the return arc by :math:`s =
|e_2|` from 0 to :math:`S` with :math:`b(s) \in [b_-, b_+]`: it lasts
:math:`\int_0^S ds/b` and is constrained by :math:`\int_0^S s\,ds/b = X`; it ends
at the crossing :math:`(0, -S)`. Every admissible disturbance is such a pair of
measurable functions, and conversely.

Value function. By homogeneity (:math:`(e_1, e_2, t) \mapsto (\lambda^2 e_1,
\lambda e_2, \lambda t)` maps solutions to solutions) the supremum of the time
to the origin from :math:`(0, v)` is :math:`c^* v` for a constant
:math:`c^*`, which must satisfy the Bellman equation over one half-turn,
:math:`c^* v = \sup\,[t_\text{half} + c^* S]`. Its solution:

* away arc: time and peak both decrease pointwise in :math:`\alpha`, and the rest
  grows with :math:`X`, so :math:`\alpha \equiv a_1` (:math:`w = N
  \operatorname{sign}(e_1)`): time :math:`v/a_1`, :math:`X = v^2/(2a_1)`;
* return arc: for a fixed :math:`S` maximising :math:`\int 1/b` under the linear
  constraint :math:`\int s/b = X` is a bath-tub problem: :math:`b = b_-` on the
  slow start :math:`s < \sigma`, :math:`b = b_+` after (:math:`w = +N
  \operatorname{sign}(e_1)`, then :math:`-N\operatorname{sign}(e_1)`); then
  :math:`S^2 = 2b_+X - m\sigma^2`, :math:`m = b_+/b_- - 1`, and the objective
  :math:`\sigma/b_- + (S-\sigma)/b_+ + c^* S` is concave in :math:`\sigma` with
  its maximum at :math:`S = (1 + c^* b_+)\sigma`, i.e. on the parabola
  :math:`|e_1| = \gamma e_2^2`, :math:`\gamma = ((1+c^*b_+)^2 - 1)/(2b_+)`.
  The optimum is :math:`\sqrt{2b_+X}\sqrt{(1+c^*b_+)^2+m}/b_+`.

With :math:`X = v^2/(2a_1)` the Bellman equation becomes
:math:`c^* - 1/a_1 = (p/b_+)\sqrt{(1+c^*b_+)^2 + m}`, :math:`p^2 = b_+/a_1`, whose
right-hand side is a contraction in :math:`c^*` (slope :math:`< p < 1`); squaring
gives :math:`(1-p^2)c^2 - 4c/a_1 + (1/a_1)(1/a_1 - 1/b_-) = 0` and

.. math::

    c^* = \frac{2/a_1 + \sqrt{4/a_1^2 + (1-p^2)(1/a_1)(1/b_- - 1/a_1)}}{1-p^2}.

Rigour. For any disturbance, the half-turn optimum gives
:math:`t_k + c^* v_{k+1} \le c^* v_k` for successive crossing speeds; summing,
the time to the :math:`K`-th crossing is :math:`\le c^* v_0 - c^* v_K \le
c^* v_0`, and :math:`v_K \to 0` geometrically (:math:`v_{k+1} \le \sqrt{q}\,v_k`,
:math:`q = b_+/a_1 = (\mu_2-\mu_1+N)/(\mu_2+\mu_1-N) < 1` iff :math:`\mu_1 > N`),
so the total time (the accumulation point of the Zeno sequence of crossings)
is :math:`\le c^* v_0`. The feedback disturbance "adversarial" of
:func:`simulate_events` (:math:`w = N\operatorname{sign}(e_1)` on away arcs and
on return arcs while :math:`|e_1| > \gamma e_2^2`, :math:`w = -N
\operatorname{sign}(e_1)` after) attains every inequality with equality, so the
bound is the least one. From a general state the same argument gives the
closed forms of :func:`worst_case_settling_time`: on an away arc the peak is
:math:`X = e_1 + e_2^2/(2a_1)`, reached after :math:`|e_2|/a_1`; on a return arc
from :math:`(x_0, s_0)` (magnitudes) the optimum switches on the same parabola
(immediately if :math:`x_0 \le \gamma s_0^2`).

Comparison: the classical majorant curve of the twisting literature (Levant
1993) -- :math:`w = N\operatorname{sign}(e_2)`, i.e. :math:`\mu_1` reduced to
:math:`\mu_1 - N` -- maximises the *amplitude* (:math:`e_1` peaks contract by
exactly :math:`q` per half-turn, crossing speeds by :math:`\sqrt{q}`) and takes
:math:`c_\text{maj}\,v` with :math:`c_\text{maj} = (1/a_1 + 1/\sqrt{a_1b_+})/(1-\sqrt q)`;
it is *not* the slowest disturbance (:math:`c_\text{maj} < c^*`). The simple
comparison bound that pairs the slowest return acceleration for the time with
the fastest one for the contraction, :math:`c_\text{cmp} = (1/a_1 +
1/\sqrt{a_1 b_-})/(1-\sqrt q) \ge c^*`, is also reported
(:func:`comparison_settling_time_bound`).

Disk. On an away arc the bound increases in :math:`|e_1|` and :math:`|e_2|`; on
a return arc it increases in :math:`|e_1|` at :math:`e_2 = 0` and is convex in
:math:`|e_2|` for fixed :math:`e_1` (each of its two closed forms is, and it is
:math:`C^1` across the switch). Hence its maximum over the disk
:math:`|e| \le r_0` lies on the circle, where :func:`settling_time_bound`
maximises it over the angle (a 1025-point grid refined by bounded Brent search
in the best grid cell).

Boundary layer. Definition: the layer time is the smallest :math:`t` such that
the trajectory stays in :math:`\Omega_\varepsilon` for all later times (under
the discontinuous law). Along a half-turn from :math:`(0, v)` the radius obeys
:math:`r^2 \le \max(v^2, v^4/(4a_1^2))` (on the away arc
:math:`e_1 \le (v^2-e_2^2)/(2a_1)`, on the return arc :math:`e_1 \le X -
e_2^2/(2b_+)`, and each bound of :math:`r^2` is convex in :math:`e_2^2`), and
crossing speeds never grow, so once a crossing speed is
:math:`\le v_\varepsilon = \min(\sqrt{2\varepsilon}, \sqrt{2a_1\sqrt{2\varepsilon}})`
the trajectory stays in the layer. Crossing speeds contract by at least
:math:`\sqrt{q_-}`, :math:`q_- = b_-/A_1`, so the first such crossing comes with
speed :math:`> \sqrt{q_-}v_\varepsilon` (or is the first crossing, with speed
at least :math:`v_{1,\min}(x)`), and the Bellman inequality bounds its time by
:math:`V(x) - c^*\min(\sqrt{q_-}v_\varepsilon, v_{1,\min}(x))`. States whose
whole future provably stays inside get 0. Over the disk,
:func:`layer_time_bound_disk` uses :math:`\min(V_{r_0}, \max(V_{r_0} - c^*m,\
m\,\sup_\theta (V - c^* v_{1,\min})/v_{1,\min}))`, :math:`m = \sqrt{q_-}
v_\varepsilon` (the ratio is homogeneous of degree 0, so its sup over one circle
is its sup over the plane).
"""

from twistwalk.control.certificate.certificate import Certificate, certify
from twistwalk.control.certificate.closed_form import (
    comparison_settling_time_bound,
    layer_time_bound,
    worst_case_settling_time,
)
from twistwalk.control.certificate.constants import TwistingConstants, twisting_constants
from twistwalk.control.certificate.disk import (
    DiskBound,
    layer_time_bound_disk,
    settling_time_bound,
)
from twistwalk.control.certificate.events import POLICIES, EventSimulation, simulate_events
from twistwalk.control.certificate.montecarlo import MonteCarloResult, monte_carlo
from twistwalk.control.certificate.search import CertifiedGains, certified_gains

__all__ = [
    "POLICIES",
    "Certificate",
    "CertifiedGains",
    "DiskBound",
    "EventSimulation",
    "MonteCarloResult",
    "TwistingConstants",
    "certified_gains",
    "certify",
    "comparison_settling_time_bound",
    "layer_time_bound",
    "layer_time_bound_disk",
    "monte_carlo",
    "settling_time_bound",
    "simulate_events",
    "twisting_constants",
    "worst_case_settling_time",
]
