"""One self-contained HTML page per flight: Table 1, the referee, the drones, the pictures, the event log."""

from __future__ import annotations

import base64
import html
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from groundctl.pictures import PICTURES
from groundctl.records import FlightRecord

REPORT_FILE = "report.html"
TABLE1_ROWS = (
    ("total_simulation_time_s", "Total simulation time", "{:.2f} s"),
    ("total_path_planning_time_s", "Total path planning time", "{:.3f} s"),
    ("average_path_planning_time_s", "Average path planning time", "{:.4f} s"),
    ("average_path_length_steps", "Average path length", "{:.2f} steps"),
    ("average_optimal_length_steps", "Average optimal length", "{:.2f} steps"),
    ("optimality_ratio", "Optimality ratio", "{:.3f}"),
    ("average_fuel_consumed", "Average fuel consumed", "{:.2f} units"),
    ("total_refuels", "Total refuels", "{:.0f}"),
    ("replans", "Replans", "{:.0f}"),
)
"""Table 1 of the paper, in its order, as `groundctl fly` prints it (groundctl.report.format_table1)."""
DRONE_COLUMNS = (
    ("id", "drone"), ("status", "status"), ("goal", "goal"), ("start_step", "start"), ("end_step", "landed"),
    ("path_length_steps", "steps"), ("fuel_burned", "fuel burned"), ("refuels", "refuels"),
    ("replans", "replans"), ("optimal_length_steps", "optimal steps"), ("optimal_cost", "optimal cost"),
)
PICTURE_TITLES = {"trajectories-3d": "Routes in 3D, planned and flown", "top-view": "Top view",
                  "fuel": "Fuel over time", "altitude": "Altitude over time", "timeline": "Event timeline"}
_CSS = """
body { font-family: sans-serif; margin: 1.5em auto; max-width: 1100px; color: #222; }
h1 { margin-bottom: 0.2em; } .verdict-ok { color: #1a7f37; } .verdict-failed { color: #c62828; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.2em 0.6em; text-align: left; }
th { background: #f0f0f0; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
figure { margin: 1em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
.events { max-height: 40em; overflow-y: auto; }
"""


def _cell(value: object) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, list):
        return "(" + ", ".join(str(v) for v in value) + ")"
    return str(value)


def _num_class(value: object) -> str:
    return ' class="num"' if isinstance(value, (int, float)) and not isinstance(value, bool) else ""


def _table(table_id: str, header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "\n".join("<tr>" + "".join(f"<td{_num_class(v)}>{html.escape(_cell(v))}</td>" for v in row) + "</tr>"
                     for row in rows)
    return f'<table id="{table_id}">\n<thead><tr>{head}</tr></thead>\n<tbody>\n{body}\n</tbody>\n</table>'


def _table1(report: Mapping[str, Any]) -> str:
    table1 = report.get("table1") or {}
    rows = []
    for key, label, fmt in TABLE1_ROWS:
        value = table1.get(key)
        text = fmt.format(value) if isinstance(value, (int, float)) else "-"
        if key == "optimality_ratio" and report.get("objective"):
            text += f" ({report['objective']})"
        rows.append((label, text))
    return _table("table1", ("metric", "as flown"), rows)


def _referee(report: Mapping[str, Any]) -> str:
    referee = report.get("referee")
    if not isinstance(referee, dict):
        return '<p id="referee">No referee: the flight was not on the bundled emulator.</p>'
    rows = [(k.replace("_", " "), v) for k, v in referee.items() if isinstance(v, (int, float))]
    return _table("referee", ("count", "value"), rows)


def _drones(report: Mapping[str, Any]) -> str:
    rows = [[d.get(key) for key, _ in DRONE_COLUMNS] for d in report.get("drones", []) if isinstance(d, dict)]
    return _table("drones", [label for _, label in DRONE_COLUMNS], rows)


def _events(events: Sequence[Mapping[str, Any]]) -> str:
    rows = [(e.get("step"), e.get("kind"), e.get("drone") or "-", e.get("message")) for e in events]
    return '<div class="events">' + _table("events", ("step", "kind", "drone", "message"), rows) + "</div>"


def _figures(picture_dir: Path) -> str:
    parts = []
    for stem in PICTURES:
        path = picture_dir / f"{stem}.png"
        if not path.exists():
            continue
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        title = PICTURE_TITLES.get(stem, stem)
        parts.append(f'<figure id="fig-{stem}"><img class="picture" alt="{html.escape(title)}" '
                     f'src="data:image/png;base64,{data}"><figcaption>{html.escape(title)}</figcaption></figure>')
    return "\n".join(parts)


def render_html(flight: FlightRecord, picture_dir: Path) -> str:
    """The report page, with every PNG of ``picture_dir`` embedded (no file or network needed to open it)."""
    report = flight.report
    ok = report.get("exit_code") == 0
    verdict = "OK" if ok else "FAILED"
    title = f"groundctl flight report: {flight.name}"
    message = report.get("message") or ""
    summary = (f"Mission <b>{html.escape(flight.name)}</b>, {len(flight.drones)} drones, final step "
               f"{flight.final_step}, wall time {float(report.get('wall_time_s') or 0.0):.1f} s, exit code "
               f"{html.escape(str(report.get('exit_code')))}.")
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{html.escape(title)}</title>
<style>{_CSS}</style>
</head>
<body>
<h1 id="title">{html.escape(title)}</h1>
<p id="verdict" class="verdict-{verdict.lower()}"><b>Result: {verdict}</b> {html.escape(message)}</p>
<p>{summary}</p>
<h2>Table 1 (as flown)</h2>
{_table1(report)}
<h2>Referee</h2>
{_referee(report)}
<h2>Drones</h2>
{_drones(report)}
<h2>Pictures</h2>
{_figures(picture_dir)}
<h2>Event log</h2>
{_events(flight.events)}
</body>
</html>
"""


def write_html_report(flight: FlightRecord, picture_dir: Path, path: Path | None = None) -> Path:
    """Write ``report.html`` (default: in the flight's output folder); returns its path."""
    target = path if path is not None else flight.out_dir / REPORT_FILE
    target.write_text(render_html(flight, picture_dir), encoding="utf-8")
    return target


__all__ = ["REPORT_FILE", "render_html", "write_html_report"]
