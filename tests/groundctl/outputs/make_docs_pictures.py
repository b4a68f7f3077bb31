"""``python -m tests.groundctl.outputs.make_docs_pictures [OUT_DIR [DYNAMIC_OUT_DIR]]``: docs/outputs.md's pictures.

From a recorded fleet5 flight (default out/, the README's `groundctl fly ... --out out/`): the
five pictures as small PNGs (the fuel chart also as SVG), a short GIF, the replay screen (SVG), the top of
report.html as Chromium shows it, and the exported GeoJSON routes drawn from the file as a map tool would.
With a second folder (a flight of missions/dynamic.yaml), its top view, fuel chart and timeline too.
"""

from __future__ import annotations

import asyncio
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from matplotlib.figure import Figure
from PIL import Image

from groundctl.animation import write_animation
from groundctl.flight_outputs import write_outputs
from groundctl.pictures import write_pictures
from groundctl.records import load_flight
from groundctl.tui.replay_app import ReplayApp

REPO = Path(__file__).resolve().parents[3]
DOCS = REPO / "docs" / "outputs"


def replay_screenshot(out: Path, step: int) -> None:
    flight = load_flight(out)

    async def run() -> None:
        app = ReplayApp(flight, paused=True)
        async with app.run_test(size=(150, 42)) as pilot:
            await pilot.pause()
            app.action_seek(step - app.playback.step)
            await pilot.press("f")  # follow the selected drone's altitude
            await pilot.pause(0.3)
            app.save_screenshot(str(DOCS / "replay.svg"))

    asyncio.run(run())


def html_screenshot(out: Path) -> None:
    with tempfile.TemporaryDirectory() as profile:
        shot = Path(profile) / "shot.png"
        subprocess.run(["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                        "--disable-component-update", "--disable-sync", "--no-first-run",
                        f"--user-data-dir={profile}/p", "--window-size=1000,1300", f"--screenshot={shot}",
                        (out / "report.html").as_uri()], capture_output=True, timeout=120, check=True)
        with Image.open(shot) as image:
            image.convert("RGB").resize((600, 780)).save(DOCS / "report-html.png", optimize=True)


def geojson_map(routes: Path) -> None:
    doc = json.loads((routes / "fleet5.geojson").read_text())
    fig = Figure(figsize=(6, 5), dpi=70)
    ax = fig.add_subplot()
    for feature in doc["features"]:
        geometry = feature["geometry"]
        if geometry["type"] == "LineString":
            lon = [c[0] for c in geometry["coordinates"]]
            lat = [c[1] for c in geometry["coordinates"]]
            ax.plot(lon, lat, lw=1.8, label=feature["properties"]["drone"])
        else:
            ax.plot(*geometry["coordinates"][:2], marker="^", color="green", ls="")
    ax.set_xlabel("longitude (deg)")
    ax.set_ylabel("latitude (deg)")
    ax.set_title("fleet5.geojson: the routes on a lon/lat map")
    ax.ticklabel_format(useOffset=False)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(DOCS / "geojson.png", metadata={"Software": None})


def main() -> int:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("out")
    flight = load_flight(out)
    DOCS.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as scratch:
        for path in write_pictures(flight, scratch, formats=("png",), dpi=60):
            shutil.copy(path, DOCS / path.name)
        fuel = [p for p in write_pictures(flight, Path(scratch) / "svg", formats=("svg",)) if p.stem == "fuel"]
        shutil.copy(fuel[0], DOCS / "fuel.svg")
        routes = Path(scratch) / "routes"
        subprocess.run([sys.executable, "-m", "groundctl.cli", "plan", str(REPO / "missions" / "fleet5.yaml"),
                        "--export", str(routes)], capture_output=True, check=False)
        geojson_map(routes)
    write_outputs(flight)
    html_screenshot(out)
    write_animation(flight, DOCS / "flight.gif", fps=5, duration_s=8.0, dpi=50)
    replay_screenshot(out, 12)
    if len(sys.argv) > 2:
        dynamic = load_flight(Path(sys.argv[2]))
        with tempfile.TemporaryDirectory() as scratch:
            for path in write_pictures(dynamic, scratch, formats=("png",), dpi=60):
                if path.stem in ("top-view", "fuel", "timeline"):
                    shutil.copy(path, DOCS / f"dynamic-{path.name}")
    for path in sorted(DOCS.iterdir()):
        print(f"{path.relative_to(REPO)}  {path.stat().st_size / 1024:.0f} KiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
