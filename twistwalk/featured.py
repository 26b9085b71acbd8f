"""The toolkit's featured controller: the defaults of ``twistwalk simulate``, one definition.

The implicit twisting law with the contact-feasible projection is the one setting that
walks the paper's pushed scenario at h = 5e-4, 1e-3 and 2e-3 s with little chattering; the
stance ankle's gains adapted to its acceleration authority and h = 2e-4 s make every joint
settle to |e1| <= 1e-3 rad and |e2| <= 1e-2 rad/s after every impact; the balance
barrier (capture point kept within 2 cm of the reference's) makes it walk from an
initial error (measured: docs/walking-laws.md); the implicit law solved at a step
λ = 20 ms instead of h (a bounded gain near the origin, no chattering against a
compliant foot) and landings counted only within 0.05 rad of flat make the walk
transfer to MuJoCo's soft contacts (measured: docs/transfer.md); λ applies where the
contact is compliant (MuJoCo), the own engine's rigid contact keeps the law at h (its
settling to the tolerance after every impact stays 0.27 s); the gains of the joints whose
acceleration authority has room (the swing ankle: 50 times the rules' μ1 + μ2) are raised
within the tuning rules to a sum of 0.1 b_i, so that a velocity error kicked into the
light foot at a landing is removed five times faster: with it the walk survives delay,
actuator lag and rate noise in both engines (docs/transfer.md, "Parasitic dynamics").
``ScenarioOptions()`` keeps the paper's controller (boundary layer 0.1, no projection,
the rules' gains, h = 1e-3 s) as its default. This module imports nothing, so that the
command line can read it without loading the toolkit.
"""

__all__ = ["FEATURED"]

#: ScenarioOptions fields of the featured controller
#: (:func:`twistwalk.pipeline.featured_options` builds the scenario).
FEATURED: dict[str, object] = {
    "law": "implicit",
    "boundary_layer": 0.1,
    "contact_feasible": True,
    "authority_gains": True,
    "authority_raise_fraction": 0.1,
    "dt_s": 2e-4,
    "dcm_barrier": True,
    "law_time_constant_s": 0.02,
    "law_time_constant_scope": "compliant",
    "landing_pitch_max_rad": 0.05,
}
