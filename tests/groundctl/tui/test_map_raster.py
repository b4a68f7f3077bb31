"""The map raster, without an app: what each view draws where."""

from __future__ import annotations

import pytest

from groundctl.tui.widgets import map_raster as mr
from planner.world.types import Cell
from tests.groundctl.tui.snapshots_data import tiny_snapshot


def texts(raster: mr.MapRaster) -> list[str]:
    return ["".join(text for text, _ in row) for row in raster.rows]


def test_slice_draws_each_layer_north_up() -> None:
    raster = mr.rasterize(tiny_snapshot(), "slice", 0, selected=None, show_wind=False)
    assert (raster.width_cells, raster.height_cells) == (4, 3)
    # Top row is y=2 (north): storm, free, free, turbulence.
    assert texts(raster) == [
        "▒▒ · ·~~",
        " ·██d1 ·",
        "S  · ·P ",
    ]
    assert raster.rows[1][2][1] == mr.STYLE_DRONE


def test_selected_drone_shows_route_goal_and_stays_visible_off_level() -> None:
    raster = mr.rasterize(tiny_snapshot(), "slice", 0, selected="d2", show_wind=False)
    rows = texts(raster)
    # d2 flies at z=1 but is selected, so the z=0 slice still shows it, highlighted; d1 stays at its level.
    assert rows[0][6:8] == "d2" and raster.rows[0][3][1] == mr.STYLE_SELECTED
    assert rows[1][4:6] == "d1"
    # Its route (2,1,1) and goal (0,0,1) are at z=1: not in this slice.
    assert "◎" not in "".join(rows)
    upper = mr.rasterize(tiny_snapshot(), "slice", 1, selected="d2", show_wind=False)
    assert texts(upper)[2][0:2] == "◎ "
    assert texts(upper)[1][0:2] == "✈ "
    assert texts(upper)[1][4:6] == "··"
    # d1 (z=0) is not drawn in the z=1 slice.
    assert "d1" not in "".join(texts(upper))


def test_wind_arrows_only_when_asked() -> None:
    calm = mr.rasterize(tiny_snapshot(), "slice", 0, None, show_wind=False)
    windy = mr.rasterize(tiny_snapshot(), "slice", 0, None, show_wind=True)
    assert texts(calm)[2][4:6] == " ·"
    assert texts(windy)[2][4:6] == "→ "


def test_front_projection_shows_every_altitude() -> None:
    raster = mr.rasterize(tiny_snapshot(), "front", 0, None, show_wind=False)
    rows = texts(raster)
    assert (raster.width_cells, raster.height_cells) == (4, 2)
    # Top row z=1: traffic at x=0, d2 at x=3. Bottom row z=0: the storm at x=0 wins over the station on the
    # same line of sight (closures are drawn above pads), obstacle shading at x=1, d1 at x=2.
    assert rows[0][0:2] == "✈ " and rows[0][6:8] == "d2"
    assert rows[1][0:2] == "▒▒" and rows[1][4:6] == "d1"
    assert rows[1][2:4] in {"░░", "▒▒", "▓▓", "██"}


def test_screen_to_cell_and_drone_at_invert_the_drawing() -> None:
    snapshot = tiny_snapshot()
    size = snapshot.airspace.size
    # Column 5 is the second character of grid column 2; row 1 is y=1.
    assert mr.screen_to_cell("slice", size, 5, 1) == (2, 1)
    assert mr.screen_to_cell("slice", size, 8, 0) is None
    assert mr.screen_to_cell("slice", size, 0, 3) is None
    assert mr.drone_at(snapshot, "slice", 0, 2, 1) == "d1"
    assert mr.drone_at(snapshot, "slice", 0, 1, 1) is None
    # In the side view (y across, z up) d2 is at (2, 1).
    assert mr.screen_to_cell("side", size, 4, 0) == (2, 1)
    assert mr.drone_at(snapshot, "side", 0, 2, 1) == "d2"


def test_view_titles_and_unknown_view() -> None:
    assert mr.view_title("slice", 3, (30, 30, 30)) == "slice z=3/29 · x→ y↑"
    assert mr.view_title("side", 0, (30, 30, 30)) == "side projection along x · y→ z↑"
    with pytest.raises(ValueError):
        mr.rasterize(tiny_snapshot(), "oblique", 0, None, False)


def test_landed_drones_leave_the_map() -> None:
    snapshot = tiny_snapshot()
    from tests.groundctl.tui.fake_controller import with_drone
    landed = with_drone(snapshot, "d1", state="landed", cell=Cell(2, 1, 0))
    assert "d1" not in "".join(texts(mr.rasterize(landed, "slice", 0, None, False)))
