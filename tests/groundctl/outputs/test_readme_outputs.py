"""The README's "After the flight" commands, each run exactly as written, and what each leaves behind."""

from __future__ import annotations

import json
import os
import shlex
import shutil
from pathlib import Path

import pytest
from PIL import Image

from groundctl.pictures import FORMATS, PICTURES
from tests.fresh_clone import ReadmeFlight
from tests.groundctl.outputs.conftest import REPO, option_value, readme_command, readme_output_commands, run_readme
from tests.groundctl.tui.test_tmux import Tmux

pytestmark = [pytest.mark.sitl, pytest.mark.slow]


def test_the_block_holds_the_five_commands() -> None:
    programs = [" ".join(c.split()[:2]) for c in readme_output_commands()]
    assert programs == ["groundctl fly", "groundctl report", "groundctl animate", "groundctl replay",
                        "groundctl plan", "groundctl export"]


def test_fly_ends_by_writing_the_mission_copy_pictures_and_report(fleet5_out: Path) -> None:
    assert (fleet5_out / "mission.yaml").read_bytes() == (REPO / "missions" / "fleet5.yaml").read_bytes()
    for stem in PICTURES:
        for fmt in FORMATS:
            assert (fleet5_out / "pictures" / f"{stem}.{fmt}").stat().st_size > 5000, (stem, fmt)
    assert "<title>groundctl flight report: fleet5</title>" in (fleet5_out / "report.html").read_text()


def test_report_redraws_a_recorded_flight(fleet5_out: Path, readme_flight: ReadmeFlight) -> None:
    shutil.rmtree(fleet5_out / "pictures")
    (fleet5_out / "report.html").unlink()
    done = run_readme(readme_flight, readme_command("groundctl report"), timeout_s=120)
    assert done.returncode == 0, done.stderr
    assert "Wrote 10 pictures" in done.stdout
    assert sorted(p.name for p in (fleet5_out / "pictures").iterdir()) == sorted(
        f"{s}.{f}" for s in PICTURES for f in FORMATS)
    assert (fleet5_out / "report.html").stat().st_size > 50_000


def test_animate_writes_a_gif_at_the_asked_rate_and_length(fleet5_out: Path, readme_flight: ReadmeFlight) -> None:
    command = readme_command("groundctl animate")
    gif = fleet5_out / "flight.gif"
    gif.unlink(missing_ok=True)
    done = run_readme(readme_flight, command, timeout_s=180)
    assert done.returncode == 0, done.stderr
    fps, duration_s = int(option_value(command, "--fps")), float(option_value(command, "--duration-s"))
    with Image.open(gif) as image:
        assert image.n_frames == round(fps * duration_s)
        assert image.info["duration"] == 1000 / fps
        first = image.convert("RGB").tobytes()
        image.seek(image.n_frames // 2)
        middle = image.convert("RGB").tobytes()
    assert first != middle  # the drones moved


def test_plan_export_writes_every_exchange_file(readme_flight: ReadmeFlight) -> None:
    command = readme_command("groundctl plan")
    out = readme_flight.clone / option_value(command, "--export")
    shutil.rmtree(out, ignore_errors=True)
    done = run_readme(readme_flight, command, timeout_s=180)
    assert done.returncode == 0, done.stderr
    ids = [f"d{i}" for i in range(1, 6)]
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [*(f"{i}.plan" for i in ids), *(f"{i}.waypoints" for i in ids), "fleet5.geojson", "fleet5.kml"])
    assert json.loads((out / "d1.plan").read_text())["fileType"] == "Plan"
    assert (out / "d1.waypoints").read_text().startswith("QGC WPL 110\n")


def test_export_writes_the_flown_routes(fleet5_out: Path, readme_flight: ReadmeFlight) -> None:
    command = readme_command("groundctl export")
    out = readme_flight.clone / option_value(command, "--to")
    shutil.rmtree(out, ignore_errors=True)
    done = run_readme(readme_flight, command, timeout_s=120)
    assert done.returncode == 0, done.stderr
    assert "exported 5 routes" in done.stdout
    doc = json.loads((out / "fleet5.geojson").read_text())
    assert sum(1 for f in doc["features"] if f["geometry"]["type"] == "LineString") == 5


def test_replay_runs_in_a_real_terminal_and_quits(fleet5_out: Path, readme_flight: ReadmeFlight,
                                                  tmp_path: Path) -> None:
    command = readme_command("groundctl replay")
    tmux = Tmux(tmp_path)
    env = {"PATH": os.environ.get("PATH", ""), "TERM": "xterm-256color", "HOME": os.environ.get("HOME", "/tmp"),
           "PYTHONPATH": str(readme_flight.clone), "LANG": "C.UTF-8"}
    tmux.start(["bash", "-c", f"cd {shlex.quote(str(readme_flight.clone))} && {command}"], env)
    try:
        tmux.wait(lambda: "REPLAY PLAYING" in tmux.screen() and "d5" in tmux.screen(), 30, "the replay playing")
        tmux.keys("Space")
        tmux.wait(lambda: "REPLAY PAUSED" in tmux.screen(), 10, "the replay paused")
        tmux.keys("q")
        tmux.wait(tmux.exit_file.exists, 10, "the replay to exit")
        assert tmux.exit_file.read_text().strip() == "0"
        assert "Traceback" not in tmux.screen()
    finally:
        tmux.close()
