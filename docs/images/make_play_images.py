"""Retake the README's playback screenshots: a run's HTML page, ended at a given time.

    python docs/images/make_play_images.py          # needs chromium

Each page is the run cut at ``t`` (so the page's last frame is the picture), played
once, and rendered by headless Chromium at 1024 x 768.
"""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from pathtrack import runs
from pathtrack._cli_play import plan_experiment
from pathtrack.experiment import load_experiment
from pathtrack.viewer import Viewer

HERE = Path(__file__).resolve().parent
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--host-resolver-rules=MAP * ~NOTFOUND", "--window-size=1024,768",
         "--virtual-time-budget=8000"]
SHOTS = {  # image: (experiment, case, controller, time [s])
    "play_planar2.png": ("paper", "nominal", "conventional", 0.55),
    "play_ur5.png": ("ur5", None, "proposed", 0.5),
}


def _cut(rollout, t_end: float):
    k = int(np.searchsorted(rollout.t, t_end)) + 1
    arrays = {f.name: getattr(rollout, f.name)[:k] for f in dataclasses.fields(rollout)
              if isinstance(getattr(rollout, f.name), np.ndarray)}
    diagnostics = {name: values[:k] for name, values in rollout.diagnostics.items()}
    return dataclasses.replace(rollout, **arrays, diagnostics=diagnostics)


def main() -> None:
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise SystemExit("chromium is not installed")
    for image, (name, case, controller, t_end) in SHOTS.items():
        experiment = load_experiment(name)
        dynamics, plan = plan_experiment(experiment)
        specs = (runs.paper_runs() if name == "paper" else
                 runs.specs_from_tables(experiment.tables, experiment.robot.nv,
                                        robot=experiment.robot))
        spec = next(s for s in specs if s.controller.value == controller
                    and (case is None or s.case == case))
        result = runs.run(spec, dynamics, plan)
        with tempfile.TemporaryDirectory() as folder:
            page = Path(folder) / "page.html"
            with Viewer(experiment.robot, open=False) as viewer:
                viewer.export_html(page, _cut(result.rollout, t_end), coords=dynamics.coords,
                                   nominal=plan, loop=False)
            for attempt in range(3):  # headless Chromium now and then hangs: retry
                try:
                    subprocess.run([chromium, *FLAGS, f"--user-data-dir={folder}/p{attempt}",
                                    f"--screenshot={HERE / image}", page.as_uri()],
                                   check=True, capture_output=True, timeout=90)
                    break
                except subprocess.TimeoutExpired:
                    continue
        print(f"wrote {HERE / image}: {name} {spec.case} {controller} at {t_end} s")


if __name__ == "__main__":
    main()
