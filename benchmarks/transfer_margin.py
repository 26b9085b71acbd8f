"""Is the featured walk a knife edge? Each featured parameter moved by -20 % and +20 %.

On the default cell of each engine (the own engine at the featured h; MuJoCo at the
featured h and at h = 1e-3 s, default contact), the paper's scenario (8 steps, the
50 N push) is walked with the featured controller and with one parameter at a time
scaled by 0.8 and 1.2: the balance barrier's band and rate, the ZMP margin, the
gains (mu1 and mu2 of the tuning rules, both scaled; the stance ankle then adapted
to the authority as usual) and, when the featured controller has one, the implicit
law's time constant (where the engine uses it) and the fraction of the authority the
raised gains take. Printed: a table, walked or fell (time, reason), per cell.

Exit code: 0 when every run walks, 1 otherwise.

Run: python benchmarks/transfer_margin.py [--scale 0.2] [--cells own,mujoco,mujoco-1e-3]
(needs mujoco for the MuJoCo cells: pip install 'twistwalk[mujoco]')
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

from twistwalk.gaitopt import load_default_reference
from twistwalk.model import load_biped
from twistwalk.pipeline import featured_options, run_scenario, tune_for_scenario

CELLS = {
    "own": {"engine": "twistwalk"},
    "mujoco": {"engine": "mujoco"},
    "mujoco-1e-3": {"engine": "mujoco", "dt_s": 1e-3},
}


def parameters(base) -> list[str]:
    """The featured parameters that are varied (lambda where used, the raise fraction if set)."""
    names = ["dcm_band_m", "dcm_rate_1_s", "zmp_margin_m", "gains"]
    if getattr(base, "law_step_s", None):  # lambda used in this engine
        names.append("law_time_constant_s")
    if getattr(base, "authority_raise_fraction", None):
        names.append("authority_raise_fraction")
    return names


def varied(base, name: str, factor: float, biped, ref):
    """The options with ``name`` scaled by ``factor`` (gains: the rules' mu1, mu2 scaled)."""
    if name == "gains":
        tuning = tune_for_scenario(biped, ref, base)
        return dataclasses.replace(base, gains=(factor * tuning["mu1"], factor * tuning["mu2"]))
    return dataclasses.replace(base, **{name: factor * getattr(base, name)})


def outcome(res) -> str:
    s = res.summary
    if s["fell"]:
        return f"FELL {s['fall_time_s']:.2f} s ({(s['fall_reason'] or '').split(':')[0]})"
    if s["steps_completed"] < s["steps_requested"]:
        return f"stopped after {s['steps_completed']} steps"
    settle = s["tolerance_settling_max_s"]
    return "walks" + ("" if settle is None else f" ({settle:.2f} s)")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scale", type=float, default=0.2, help="relative change (default 0.2)")
    parser.add_argument("--cells", default=",".join(CELLS), help="cells, comma-separated")
    args = parser.parse_args()
    cells = [c.strip() for c in args.cells.split(",")]
    unknown = [c for c in cells if c not in CELLS]
    if unknown:
        print(f"unknown cells {unknown}; known: {list(CELLS)}", file=sys.stderr)
        return 2
    biped, ref = load_biped(), load_default_reference()
    factors = (1.0 - args.scale, 1.0 + args.scale)
    bases = {cell: featured_options(**CELLS[cell]) for cell in cells}
    names = list(dict.fromkeys(n for b in bases.values() for n in parameters(b)))
    rows, all_walk = [], True
    for cell, base in bases.items():
        nominal = outcome(run_scenario(biped, ref, base))
        all_walk &= nominal.startswith("walks")
        row = [cell, f"{base.dt_s:g}", nominal]
        used = parameters(base)
        for name in names:
            for f in factors:
                if name not in used:  # e.g. lambda in the rigid engine (not used there)
                    row.append("-")
                    continue
                o = outcome(run_scenario(biped, ref, varied(base, name, f, biped, ref)))
                all_walk &= o.startswith("walks")
                row.append(o)
        rows.append(row)
    head = ["cell", "h (s)", "featured"] + [f"{n} x{f:g}" for n in names for f in factors]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for row in rows:
        print("| " + " | ".join(row) + " |")
    print("every run walks: " + ("yes" if all_walk else "NO"))
    return 0 if all_walk else 1


if __name__ == "__main__":
    sys.exit(main())
