"""Text over the 3D view: time, step, push and fall of each run shown, frame by frame.

Meshcat's scene graph has no text primitive, so the text is an HTML overlay:

* :func:`run_texts` computes, for every display frame, the status line of a run
  (``t = 1.083 s · step 3 · push 50 N``) and the frame from which its fall
  banner (``FELL at t = 1.154 s (reason)``) shows — a pure function of the frame
  times and the run's record;
* the texts travel in the scene itself, as the property ``twistwalk_overlay`` of
  the meshcat node ``/meshcat/overlay`` (so the static HTML and every browser that
  connects to the live server receive them with the scene);
* :data:`OVERLAY_JS`, added to the page (:func:`inject_overlay` for the static
  HTML; the live server's ``index.html`` is served with it), draws the texts of
  the frame the animation shows in a ``<div id="twistwalk-overlay">``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "OVERLAY_JS",
    "OVERLAY_NODE",
    "OVERLAY_PROPERTY",
    "RunTexts",
    "fall_banner",
    "inject_overlay",
    "run_texts",
]

#: Meshcat node (under ``/meshcat``) that holds the overlay texts ...
OVERLAY_NODE = "overlay"
#: ... as this property of its three.js object (meshcat lowers property names).
OVERLAY_PROPERTY = "twistwalk_overlay"


@dataclass(frozen=True)
class RunTexts:
    """What the overlay shows for one run.

    Attributes
    ----------
    name : str
        Run label.
    lines : tuple of str
        Status line of each display frame.
    fall_from : int
        First frame showing the fall banner, -1 if the run did not fall.
    fall_text : str
        The fall banner (empty if it did not fall).
    """

    name: str
    lines: tuple[str, ...]
    fall_from: int
    fall_text: str

    def as_json(self) -> dict:
        """Plain dict for the scene (:data:`OVERLAY_PROPERTY`)."""
        return {
            "name": self.name,
            "lines": list(self.lines),
            "fall_from": self.fall_from,
            "fall_text": self.fall_text,
        }


def fall_banner(fall_time_s: float | None, reason: str) -> str:
    """``FELL at t = 1.154 s (reason)``; without a known time, ``FELL (reason)``."""
    when = "" if fall_time_s is None else f" at t = {fall_time_s:.3f} s"
    why = f" ({reason})" if reason else ""
    return f"FELL{when}{why}"


def run_texts(
    name: str,
    frame_time_s: np.ndarray,
    motion_end_s: float,
    force_N: np.ndarray,
    step_index: np.ndarray | None = None,
    sample_time_s: np.ndarray | None = None,
    fell: bool | None = None,
    fall_time_s: float | None = None,
    fall_reason: str = "",
) -> RunTexts:
    """Status line of every frame and the frame from which the fall banner shows.

    Parameters
    ----------
    name : str
        Run label.
    frame_time_s : np.ndarray
        Motion time of each display frame (s), shape (m,); frames after the end
        of the run (held) have ``motion_end_s``.
    motion_end_s : float
        Last recorded time of the run (s).
    force_N : np.ndarray
        Hip force of each frame, shape (m, 2).
    step_index, sample_time_s : np.ndarray, optional
        0-based step of each recorded sample and the sample times; the step shown
        is ``step_index + 1`` of the last sample at or before the frame time, held
        after a fall at the step of the fall (the controller may count a touch of
        the falling robot as a landing).
    fell, fall_time_s, fall_reason
        The run's fall (``summary.json``). The banner shows from the first frame
        at or after ``fall_time_s``, and at the latest from the last recorded
        frame (the simulator stops at the fall, so its time may lie after it).
    """
    t = np.asarray(frame_time_s, dtype=float)
    mag = np.hypot(*np.asarray(force_N, dtype=float).reshape(-1, 2).T)
    steps = None
    if step_index is not None and sample_time_s is not None:
        idx = np.searchsorted(np.asarray(sample_time_s), t + 1e-9, side="right") - 1
        steps = np.asarray(step_index)[np.clip(idx, 0, len(step_index) - 1)] + 1
        if fell and fall_time_s is not None:  # the falling robot's touches are no steps: hold
            k_fall = np.searchsorted(np.asarray(sample_time_s), fall_time_s + 1e-9, "right") - 1
            held = int(np.asarray(step_index)[int(np.clip(k_fall, 0, len(step_index) - 1))]) + 1
            steps = np.where(t > fall_time_s + 1e-9, held, steps)
    lines = []
    for k, tk in enumerate(t):
        parts = [f"t = {tk:.3f} s"]
        if steps is not None:
            parts.append(f"step {int(steps[k])}")
        if mag[k] > 0:
            parts.append(f"push {mag[k]:.0f} N")
        if tk >= motion_end_s - 1e-12 and k > 0 and t[k - 1] >= motion_end_s - 1e-12:
            parts.append("end of the run")
        lines.append(" · ".join(parts))
    fall_from, text = -1, ""
    if fell:
        at = fall_time_s if fall_time_s is not None else motion_end_s
        limit = min(at, motion_end_s) - 1e-9
        fall_from = int(np.argmax(t >= limit)) if np.any(t >= limit) else len(t) - 1
        text = fall_banner(fall_time_s, fall_reason)
    return RunTexts(name=name, lines=tuple(lines), fall_from=fall_from, fall_text=text)


#: Draws the overlay texts of the frame on screen (see the module docstring).
OVERLAY_JS = r"""
(function () {
  if (typeof viewer === 'undefined' || document.getElementById('twistwalk-overlay')) return;
  const box = document.createElement('div');
  box.id = 'twistwalk-overlay';
  box.style.cssText = 'position:absolute;left:10px;top:10px;z-index:10;pointer-events:none;' +
    'font:15px/1.35 sans-serif;color:#111;background:rgba(255,255,255,0.82);' +
    'padding:6px 10px;border-radius:4px;max-width:70vw;display:none';
  document.body.appendChild(box);
  const an = viewer.animator;
  // meshcat's seek() moves the clips but not the clock shown: keep them together
  const seek = an.seek.bind(an);
  an.seek = function (t) { seek(t); an.display_progress(t); };
  let shown = null;
  function data() {
    const root = viewer.scene.getObjectByName('meshcat');
    const node = root && root.getObjectByName('overlay');
    const d = node && node.twistwalk_overlay;
    return d && d.runs ? d : null;
  }
  function render() {
    const d = data();
    if (d) {
      const k = Math.max(0, Math.round((an.time || 0) * d.fps));
      const rows = d.runs.map(r => {
        const j = Math.min(k, r.lines.length - 1);
        const fell = r.fall_from >= 0 && j >= r.fall_from;
        return [r.name, r.lines[j], fell ? r.fall_text : ''];
      });
      const key = JSON.stringify(rows);
      if (key !== shown) {
        shown = key;
        box.replaceChildren(...rows.map(([name, line, fall]) => {
          const row = document.createElement('div');
          row.className = 'tw-run';
          const n = document.createElement('b');
          n.className = 'tw-name';
          n.textContent = name + ': ';
          const s = document.createElement('span');
          s.className = 'tw-status';
          s.textContent = line;
          row.append(n, s);
          if (fall) {
            const f = document.createElement('div');
            f.className = 'tw-fall';
            f.style.cssText = 'color:#fff;background:#c8102e;font-weight:bold;' +
              'font-size:18px;padding:2px 6px;margin:2px 0 4px;border-radius:3px';
            f.textContent = fall;
            row.append(f);
          }
          return row;
        }));
        box.style.display = 'block';
      }
    }
    requestAnimationFrame(render);
  }
  render();
})();
"""


def inject_overlay(page: str) -> str:
    """Add :data:`OVERLAY_JS` to an HTML page of meshcat's viewer (before ``</body>``)."""
    tag = f"<script>{OVERLAY_JS}</script>"
    i = page.rfind("</body>")
    return page + tag if i < 0 else page[:i] + tag + page[i:]
