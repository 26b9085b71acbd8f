"""The stick figure of a robot (``run.npz``'s ``skeleton_m``), from its description.

Its points: a mark on the torso, the hip, then each leg in the description's order
(left first): its joints below the hip, from the hip down, and its foot's contact
frames. The segments join them: the torso mark to the hip, each leg's chain from the
hip, and a flat foot's last corner back to its last joint (the foot's triangle). A
light module (no numpy), so that a figure worker imports it alone.
"""

from __future__ import annotations

from typing import Any

__all__ = ["TORSO_MARK", "HIP_POINT", "skeleton_point_names", "skeleton_segments"]

#: The stick figure's point on the torso (above the hip) and its hip point (both legs').
TORSO_MARK, HIP_POINT = "torso_mark", "hip"


def _leg_chain(leg: Any) -> tuple[str, ...]:
    """Return a leg's points below the hip: its joints after the first, then its contact frames."""
    return (*leg.joints[1:], *leg.contact_frames)


def skeleton_point_names(robot: Any) -> tuple[str, ...]:
    """Return the stick figure's points of ``robot`` (a description or declaration), in order."""
    return (TORSO_MARK, HIP_POINT, *(p for leg in robot.legs for p in _leg_chain(leg)))


def skeleton_segments(robot: Any) -> tuple[tuple[int, int, int], ...]:
    """Return the stick figure's segments: ``(point a, point b, leg)`` (columns, the leg's index).

    The torso's segment counts as the first leg's (it is drawn in that leg's style).
    """
    names = skeleton_point_names(robot)
    segments = [(names.index(TORSO_MARK), names.index(HIP_POINT), 0)]
    for k, leg in enumerate(robot.legs):
        chain = [HIP_POINT, *_leg_chain(leg)]
        segments += [
            (names.index(a), names.index(b), k) for a, b in zip(chain[:-1], chain[1:], strict=True)
        ]
        if len(leg.contact_frames) > 1:  # a flat foot: back from its last corner
            segments.append((names.index(leg.contact_frames[-1]), names.index(leg.joints[-1]), k))
    return tuple(segments)
