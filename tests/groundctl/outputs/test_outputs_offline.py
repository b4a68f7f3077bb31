"""The output commands and modules on a hand-built folder (no flight): pictures, HTML, replay, CLI errors."""

from __future__ import annotations

import shutil
from pathlib import Path
from xml.etree import ElementTree

import pytest
from click.testing import CliRunner
from PIL import Image

from groundctl.cli import groundctl
from groundctl.flight_outputs import write_after_flight
from groundctl.html_report import render_html
from groundctl.pictures import FORMATS, PICTURES, write_pictures
from groundctl.records import load_flight
from groundctl.replay import PlaybackClock, ReplaySource
from tests.groundctl.outputs.test_records import ROUTE_A, TINY, make_folder


def test_every_picture_is_written_and_not_blank(tmp_path: Path) -> None:
    flight = load_flight(make_folder(tmp_path))
    written = write_pictures(flight, tmp_path / "pictures")
    assert sorted(p.name for p in written) == sorted(f"{s}.{f}" for s in PICTURES for f in FORMATS)
    for path in written:
        if path.suffix == ".png":
            with Image.open(path) as image:
                colours = image.convert("RGB").getcolors(maxcolors=1 << 20)
            assert colours is not None and len(colours) > 50, path.name
        else:
            root = ElementTree.parse(path).getroot()
            assert root.tag.endswith("svg"), path.name


def test_the_same_flight_draws_the_same_bytes(tmp_path: Path) -> None:
    flight = load_flight(make_folder(tmp_path))
    first = [p.read_bytes() for p in write_pictures(flight, tmp_path / "one")]
    second = [p.read_bytes() for p in write_pictures(flight, tmp_path / "two")]
    assert first == second  # no dates in the files: the committed docs pictures diff cleanly


def test_html_embeds_every_png_and_the_tables(tmp_path: Path) -> None:
    flight = load_flight(make_folder(tmp_path))
    write_pictures(flight, tmp_path / "pictures", formats=("png",))
    page = render_html(flight, tmp_path / "pictures")
    assert page.count('src="data:image/png;base64,') == len(PICTURES)
    assert '<table id="table1">' in page and '<table id="drones">' in page and '<table id="events">' in page
    assert "No referee" in page  # this folder has no referee.json


def test_replay_snapshots_follow_the_records(tmp_path: Path) -> None:
    source = ReplaySource(load_flight(make_folder(tmp_path)))
    for step, cell in enumerate(ROUTE_A[:4]):
        a = source.snapshot(step).drones[0]
        assert a.cell == cell and a.state == "flying"
        assert a.route[0] == ROUTE_A[step] and a.next_waypoint == ROUTE_A[step + 1]
    assert source.snapshot(1).drones[0].fuel == 11.0
    assert source.snapshot(3).drones[0].replans == 1 and source.snapshot(2).drones[0].replans == 0
    assert [e.kind for e in source.events_until(2)] == ["refuel"]
    assert source.snapshot(0).airspace.closed and not source.snapshot(3).airspace.closed  # the storm, steps 0-2
    assert source.snapshot(6).drones[0].state == "landed"


def test_playback_clock_pauses_seeks_and_stops_at_the_ends() -> None:
    clock = PlaybackClock(0.0, -1.0, 10.0, speed=2.0)
    clock.advance(1.5)
    assert clock.step == 3
    clock.paused = True
    clock.advance(100.0)
    assert clock.step == 3
    clock.seek(-50)
    assert clock.position == -1.0
    clock.seek(50)
    assert clock.at_end and clock.step == 10
    clock.faster()
    assert clock.speed == 4.0
    for _ in range(20):
        clock.slower()
    assert clock.speed == 0.25


def test_write_after_flight_copies_the_mission_and_draws(tmp_path: Path) -> None:
    out = make_folder(tmp_path)
    (out / "mission.yaml").unlink()
    lines: list[str] = []

    class Stream:
        def write(self, text: str) -> None:
            lines.append(text)

        def flush(self) -> None:
            return None

    assert write_after_flight(TINY, out, Stream())  # type: ignore[arg-type]
    assert (out / "mission.yaml").read_bytes() == TINY.read_bytes()
    assert (out / "report.html").exists() and (out / "pictures" / "fuel.svg").exists()
    assert "Wrote 10 pictures" in "".join(lines)


def test_write_after_flight_reports_a_missing_report_in_one_line(tmp_path: Path) -> None:
    out = make_folder(tmp_path)
    (out / "report.json").unlink()
    lines: list[str] = []

    class Stream:
        def write(self, text: str) -> None:
            lines.append(text)

        def flush(self) -> None:
            return None

    assert not write_after_flight(TINY, out, Stream())  # type: ignore[arg-type]
    assert len(lines) == 1 and "report.json: no such file" in lines[0]


@pytest.mark.parametrize("args, message", [
    (["report", "{missing}"], "no such folder"),
    (["report", "{out}", "--mission", "{missing}"], "give the mission flown with --mission"),
    (["animate", "{out}", "--fps", "0"], "--fps must be in 1..60"),
    (["animate", "{out}", "--duration-s", "-1"], "--duration-s must be in (0, 120]"),
    (["animate", "{out}", "--output", "{out}/x.png"], "--output must end in .gif or .mp4"),
    (["replay", "{out}", "--speed", "0"], "--speed must be > 0"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path: Path, args: list[str], message: str) -> None:
    out = make_folder(tmp_path)
    values = {"out": str(out), "missing": str(tmp_path / "nowhere")}
    result = CliRunner().invoke(groundctl, [a.format(**values) for a in args])
    assert result.exit_code == 2, result.output
    assert message in result.output
    assert len(result.output.strip().splitlines()) == 1


def test_report_command_on_the_folder(tmp_path: Path) -> None:
    out = make_folder(tmp_path)
    result = CliRunner().invoke(groundctl, ["report", str(out)])
    assert result.exit_code == 0, result.output
    assert (out / "report.html").stat().st_size > 10_000


def test_animate_command_frames(tmp_path: Path) -> None:
    out = make_folder(tmp_path)
    result = CliRunner().invoke(groundctl, ["animate", str(out), "--fps", "4", "--duration-s", "1.5",
                                            "--output", str(tmp_path / "a.gif")])
    assert result.exit_code == 0, result.output
    with Image.open(tmp_path / "a.gif") as image:
        assert image.n_frames == 6 and image.info["duration"] == 250


def test_export_of_a_recorded_flight_writes_its_last_upload(tmp_path: Path) -> None:
    out = make_folder(tmp_path)
    result = CliRunner().invoke(groundctl, ["export", str(out), "--to", str(tmp_path / "x")])
    assert result.exit_code == 0, result.output
    assert "exported 1 routes" in result.output  # drone b never had an upload
    lines = (tmp_path / "x" / "a.waypoints").read_text().splitlines()
    assert lines[0] == "QGC WPL 110" and len(lines) == 1 + len(ROUTE_A) + 2
    frame = load_flight(out).mission.world.frame
    for line, cell in zip(lines[2:-1], ROUTE_A, strict=True):
        fields = line.split("\t")
        lat, lon, _ = frame.cell_to_geo(cell)
        assert abs(float(fields[8]) - lat) < 2e-7 and abs(float(fields[9]) - lon) < 2e-7
    # ROUTE_A waits once at (2, 0, 1): that item holds for a step
    assert [float(line.split("\t")[4]) for line in lines[2:-1]] == [0.0, 0.0, 0.0, 1.0, 0.0]


def test_mp4_needs_ffmpeg(tmp_path: Path) -> None:
    out = make_folder(tmp_path)
    target = tmp_path / "a.mp4"
    result = CliRunner().invoke(groundctl, ["animate", str(out), "--fps", "4", "--duration-s", "1",
                                            "--output", str(target)])
    if shutil.which("ffmpeg") is None:
        assert result.exit_code == 2 and "ffmpeg is not installed" in result.output
        assert not target.exists()
    else:
        assert result.exit_code == 0, result.output
        assert target.stat().st_size > 1000
