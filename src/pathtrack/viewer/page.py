"""Playback pages worth sharing: controls and readouts on each run's page, an index.

:func:`controls` adds to a page exported by :meth:`Viewer.export_html` a panel with
play/pause, a time slider, loop and speed, a readout of the rollout time ``t``,
``lambda`` (eq. 25) and the path error, one bar per joint for ``|tau| / limit``, and a
legend of the colours. It drives meshcat's own animation (``viewer.animator``) and
reads its clock, so the page still works as one file with no server.

:func:`share_viewer_script` moves meshcat's 0.85 MB viewer script out of a page into
one file beside it, for folders of pages (:func:`write_index` lists them).
"""

from __future__ import annotations

import html
import json
import math
import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pathtrack.viewer.frames import PlaybackFrames

#: The shared copy of meshcat's viewer script in a folder of pages.
VIEWER_SCRIPT = "meshcat.min.js"

_PANEL = """
<div id="pt-panel" style="position:fixed;left:10px;bottom:10px;z-index:10;
 background:rgba(255,255,255,0.92);border:1px solid #bbb;border-radius:6px;padding:8px 10px;
 font:13px/1.4 system-ui,sans-serif;color:#222;min-width:340px">
 <div><button id="pt-play" type="button">pause</button>
  <input id="pt-time" type="range" min="0" max="__DURATION__" step="0.001" value="0"
   style="width:200px;vertical-align:middle" aria-label="time">
  <label><input id="pt-loop" type="checkbox" __LOOP__> loop</label>
  <select id="pt-speed" aria-label="speed">
   <option>0.25</option><option>0.5</option><option selected>1</option><option>2</option>
  </select>x</div>
 <div id="pt-readout" style="font-variant-numeric:tabular-nums">t = 0.000 s</div>
 <div id="pt-bars"></div>
 <div style="margin-top:4px;font-size:12px;color:#444">
  <span style="color:#e00">&#9632;</span> link whose joint is at its torque limit
  &nbsp;<span style="color:#94f">&#9632;</span> nominal plan
  &nbsp;<span style="color:#2a6">&#9632;</span> desired path
  &nbsp;<span style="color:#16c">&#9632;</span> tool trace</div>
</div>
<script>
(function () {
  const PT = __DATA__;
  const slider = document.getElementById("pt-time");
  const readout = document.getElementById("pt-readout");
  const button = document.getElementById("pt-play");
  const bars = document.getElementById("pt-bars");
  bars.innerHTML = PT.joints.map((name, k) =>
    '<div style="display:flex;align-items:center;gap:6px;font-size:12px">' +
    '<span style="width:110px;overflow:hidden;white-space:nowrap">' + name + '</span>' +
    '<span style="flex:1;height:8px;background:#eee;position:relative">' +
    '<span id="pt-bar-' + k + '" style="position:absolute;left:0;top:0;bottom:0;' +
    'width:0;background:#16c"></span></span>' +
    '<span id="pt-ratio-' + k + '" style="width:36px;text-align:right">0.00</span></div>'
  ).join("");
  let scrubbing = false;
  function animator() { return window.viewer && window.viewer.animator; }
  function show(pageTime) {
    const f = Math.max(0, Math.min(PT.t.length - 1, Math.round(pageTime * PT.fps)));
    const lam = PT.lambda[f] === null ? "-" : PT.lambda[f].toFixed(3);
    const err = PT.error_mm[f] === null ? "-" : PT.error_mm[f].toFixed(2);
    readout.textContent = "t = " + PT.t[f].toFixed(3) + " s   \u03bb = " + lam +
      "   path error " + err + " mm";
    PT.ratio[f].forEach((r, k) => {
      const bar = document.getElementById("pt-bar-" + k);
      bar.style.width = Math.min(100, 100 * r).toFixed(1) + "%";
      bar.style.background = r >= 0.999 ? "#e00" : "#16c";
      document.getElementById("pt-ratio-" + k).textContent = r.toFixed(2);
    });
    if (!scrubbing) { slider.value = pageTime; }
  }
  function pageTime() {
    const a = animator();
    if (!a || !a.actions.length) { return 0; }
    return a.actions.reduce((m, action) => Math.max(m, action.time), 0);
  }
  function tick() {
    const a = animator();
    if (a) { button.textContent = a.playing ? "pause" : "play"; }
    show(pageTime());
    requestAnimationFrame(tick);
  }
  button.addEventListener("click", () => {
    const a = animator();
    if (!a) { return; }
    if (a.playing) { a.pause(); } else {
      if (pageTime() >= PT.duration - 1e-6) { a.reset(); }
      a.play();
    }
  });
  slider.addEventListener("input", () => {
    const a = animator();
    scrubbing = true;
    if (a) { a.pause(); a.seek(parseFloat(slider.value)); }
    show(parseFloat(slider.value));
    scrubbing = false;
  });
  document.getElementById("pt-loop").addEventListener("change", (event) => {
    const a = animator();
    if (!a) { return; }
    for (const action of a.actions) {  // THREE.LoopRepeat, forever; or play once
      action.setLoop(2201, event.target.checked ? Infinity : 1);
    }
  });
  document.getElementById("pt-speed").addEventListener("change", (event) => {
    const a = animator();
    if (a) { a.mixer.timeScale = parseFloat(event.target.value); }
  });
  requestAnimationFrame(tick);
})();
</script>
"""


def controls(frames: PlaybackFrames, *, progress: np.ndarray, error_m: np.ndarray,
             torque_ratio: np.ndarray, joint_names: Sequence[str], loop: bool) -> str:
    """The panel of a run's page (see the module), from its frames and samples.

    Args:
        frames: The frames the page's animation was built from.
        progress: ``lambda`` at every rollout sample (NaN where none), shape ``(K,)``.
        error_m: The path error at every sample, shape ``(K,)``, in [m].
        torque_ratio: ``|tau| / limit`` at every sample, shape ``(K, nv)``
            (:meth:`~pathtrack.robot.RobotModel.torque_ratio`).
        joint_names: One name per torque column.
        loop: Whether the animation loops (the checkbox's first state).
    """
    k = np.asarray(frames.sample)
    ratio = np.asarray(torque_ratio)[k]
    lam = [None if not math.isfinite(v) else round(float(v), 4) for v in progress[k]]
    data = {
        "fps": frames.fps,
        "duration": (len(frames) - 1) / frames.fps,
        "t": np.round(frames.time, 4).tolist(),
        "lambda": lam,
        "error_mm": [None if not math.isfinite(v) else round(1e3 * float(v), 3)
                     for v in np.asarray(error_m)[k]],
        "ratio": np.round(ratio, 3).tolist(),
        "joints": [html.escape(str(n)) for n in joint_names],
    }
    return (_PANEL.replace("__DATA__", json.dumps(data))
            .replace("__DURATION__", f"{data['duration']:.4f}")
            .replace("__LOOP__", "checked" if loop else ""))


def with_controls(page: str, panel: str) -> str:
    """``page`` with ``panel`` just before ``</body>``."""
    at = page.rfind("</body>")
    return page + panel if at < 0 else page[:at] + panel + page[at:]


def share_viewer_script(page: str, script: str) -> str:
    """``page`` with meshcat's inlined viewer script (``script``) replaced by a
    reference to :data:`VIEWER_SCRIPT` beside it."""
    if script not in page:
        return page
    page = page.replace(script, "", 1)
    return re.sub(r"<script>\s*</script>", f'<script src="{VIEWER_SCRIPT}"></script>', page,
                  count=1)


def viewer_script() -> str:
    """The text of meshcat's viewer script, as meshcat inlines it into a page."""
    from meshcat.servers.zmqserver import VIEWER_ROOT

    with open(os.path.join(VIEWER_ROOT, "main.min.js")) as stream:
        return "".join(stream.readlines())


def write_index(folder: str | os.PathLike[str], rows: Sequence[dict[str, Any]],
                title: str) -> Path:
    """Write ``folder/index.html``: one table row per page (its ``page``, ``case``,
    ``controller``, ``gains``, ``max_error_mm``, ``time_s``, ``end``)."""
    from pathtrack._files import write_text

    def cell(value: Any) -> str:
        if isinstance(value, float):
            return "-" if not math.isfinite(value) else f"{value:.3f}"
        return html.escape(str(value))

    body = "\n".join(
        f'<tr><td><a href="{html.escape(row["page"])}">{cell(row["case"])}</a></td>'
        f'<td>{cell(row["controller"])}</td><td>{cell(row["gains"])}</td>'
        f'<td style="text-align:right">{cell(row["max_error_mm"])}</td>'
        f'<td style="text-align:right">{cell(row["time_s"])}</td>'
        f'<td>{cell(row["end"])}</td></tr>' for row in rows)
    text = f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>body{{font:14px system-ui,sans-serif;margin:24px}}table{{border-collapse:collapse}}
td,th{{border-bottom:1px solid #ddd;padding:4px 10px}}th{{text-align:left}}</style></head>
<body><h1>{html.escape(title)}</h1>
<p>One page per run: open one to play it (time slider, play/pause, loop, speed).</p>
<table><thead><tr><th>case</th><th>controller</th><th>gains</th><th>max path error [mm]</th>
<th>time to &lambda; = 1 [s]</th><th>end</th></tr></thead>
<tbody>
{body}
</tbody></table></body></html>
"""
    return write_text(Path(folder) / "index.html", text)
