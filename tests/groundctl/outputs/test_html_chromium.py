"""report.html as a person sees it: rendered by headless Chromium (Debian's package), title, tables, pictures.

Chromium is required: without it this test fails (the README's install step installs it).
"""

from __future__ import annotations

import html
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from PIL import Image

from groundctl.pictures import PICTURES

pytestmark = [pytest.mark.sitl, pytest.mark.slow]

PROBE = """<script>
window.addEventListener("load", () => {
  const rows = [];
  for (const img of document.images) {
    const canvas = document.createElement("canvas");
    canvas.width = img.naturalWidth; canvas.height = img.naturalHeight;
    let colours = 0;
    if (img.naturalWidth > 0) {
      const g = canvas.getContext("2d"); g.drawImage(img, 0, 0);
      const d = g.getImageData(0, 0, canvas.width, canvas.height).data;
      const seen = new Set();
      for (let i = 0; i < d.length; i += 4 * 31) seen.add(d[i] + "," + d[i + 1] + "," + d[i + 2]);
      colours = seen.size;
    }
    rows.push([img.closest("figure").id, img.complete, img.naturalWidth, img.naturalHeight, colours].join(" "));
  }
  const out = document.createElement("pre"); out.id = "probe"; out.textContent = rows.join("\\n");
  document.body.appendChild(out);
});
</script>"""


def chromium(tmp_path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    binary = shutil.which("chromium")
    if binary is None:
        pytest.fail("chromium is not installed: apt-get install -y chromium (the README's install step has it)")
    profile = tmp_path / f"profile-{len(list(tmp_path.iterdir()))}"
    profile.mkdir()
    command = [binary, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
               "--disable-component-update", "--disable-sync", "--no-first-run", f"--user-data-dir={profile}",
               *args]
    return subprocess.run(command, capture_output=True, text=True, timeout=120)


def test_the_page_shows_title_tables_and_every_picture(fleet5_out: Path, tmp_path: Path) -> None:
    page = (fleet5_out / "report.html").read_text(encoding="utf-8")
    assert "http://" not in page.replace("http://www.w3.org", "") and "https://" not in page  # nothing to fetch
    probe = tmp_path / "probe.html"
    probe.write_text(page.replace("</body>", PROBE + "</body>"), encoding="utf-8")
    done = chromium(tmp_path, "--virtual-time-budget=10000", "--dump-dom", probe.as_uri())
    dom = done.stdout
    assert "<title>groundctl flight report: fleet5</title>" in dom, done.stderr[-2000:]
    assert re.search(r'<h1 id="title">groundctl flight report: fleet5</h1>', dom)
    table1 = re.search(r'<table id="table1">(.*?)</table>', dom, re.S)
    assert table1 is not None
    assert "Optimality ratio" in table1.group(1) and "Total refuels" in table1.group(1)
    drones = re.search(r'<table id="drones">.*?<tbody>(.*?)</tbody>', dom, re.S)
    assert drones is not None
    assert [html.unescape(r) for r in re.findall(r"<tr><td>(d\d)</td>", drones.group(1))] == [
        "d1", "d2", "d3", "d4", "d5"]
    assert re.search(r'<table id="referee">.*?fuel outs</td><td class="num">0</td>', dom, re.S)
    assert len(re.findall(r"<tr>", re.search(r'<table id="events">(.*?)</table>', dom, re.S).group(1))) > 20
    probe_text = re.search(r'<pre id="probe">(.*?)</pre>', dom, re.S)
    assert probe_text is not None, dom[-2000:]
    rows = [line.split() for line in probe_text.group(1).splitlines()]
    assert [r[0] for r in rows] == [f"fig-{stem}" for stem in PICTURES]
    for figure, complete, width, height, colours in rows:
        assert complete == "true" and int(width) >= 600 and int(height) >= 300, (figure, width, height)
        assert int(colours) >= 20, f"{figure} looks blank ({colours} colours)"


def test_a_screenshot_of_the_page_is_not_blank(fleet5_out: Path, tmp_path: Path) -> None:
    shot = tmp_path / "shot.png"
    chromium(tmp_path, "--window-size=1200,2400", f"--screenshot={shot}", (fleet5_out / "report.html").as_uri())
    with Image.open(shot) as image:
        assert image.size == (1200, 2400)
        colours = image.convert("RGB").getcolors(maxcolors=1 << 20)
    assert colours is not None and len(colours) > 200  # text, tables and charts, not one flat colour
