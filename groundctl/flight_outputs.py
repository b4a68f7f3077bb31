"""What `groundctl fly` leaves besides its records: the mission copy, the pictures and report.html."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TextIO

from groundctl.records import FlightRecord, RecordError, load_flight, save_mission_copy

PICTURE_DIR = "pictures"


def write_outputs(flight: FlightRecord) -> list[Path]:
    """Pictures (PNG and SVG) into ``OUT/pictures`` and the HTML report into ``OUT/report.html``."""
    from groundctl.html_report import write_html_report
    from groundctl.pictures import write_pictures

    picture_dir = flight.out_dir / PICTURE_DIR
    written = write_pictures(flight, picture_dir)
    written.append(write_html_report(flight, picture_dir))
    return written


def write_after_flight(mission_path: str | Path, out_dir: str | Path, stream: TextIO | None = None) -> bool:
    """The end of `fly`: copy the mission beside the records, then draw the pictures and the report.

    A failure here is reported in one line and does not change the flight's exit code: the flight itself
    is over and its records are written.

    Returns:
        True when everything was written.
    """
    out = stream if stream is not None else sys.stdout
    try:
        save_mission_copy(mission_path, out_dir)
        flight = load_flight(out_dir)
        written = write_outputs(flight)
    except (RecordError, OSError, ValueError) as exc:
        out.write(f"pictures and report.html not written: {exc}\n")
        out.flush()
        return False
    except Exception as exc:  # the command's edge: a drawing bug must not hide the flight's own result
        out.write(f"pictures and report.html not written: {type(exc).__name__}: {exc}\n")
        out.flush()
        return False
    out.write(f"Wrote {len(written) - 1} pictures to {Path(out_dir) / PICTURE_DIR} and {written[-1]}\n")
    out.flush()
    return True
