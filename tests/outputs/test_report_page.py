"""The report page of a result folder (issue 20, item 4): a self-contained report.html.

The HTML is checked as text (escaping, provenance, every summary value reachable) and then in a
real headless Chromium, opened from the folder as file:// with no server: its title, every figure
decoded (natural size > 0), and every internal link pointing at an element of the page.
"""
from __future__ import annotations

import json
import struct
from pathlib import Path

import pytest
from browser import browser, open_page

from mbsrail.recording.html_report import flatten, page_for_folder, render_report


def _png(width: int, height: int) -> bytes:
    """A valid grey PNG made here (no matplotlib): the page must decode it to this size."""
    import zlib

    def chunk(tag: bytes, data: bytes) -> bytes:
        body = tag + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)

    raw = b"".join(b"\x00" + b"\x80" * width for _ in range(height))
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")


SUMMARY = {
    "status": "ok", "scene_name": "ref", "scene_hash": "abc123", "seed": 7, "mbsrail_version": "0.1.0",
    "engine": "reference", "speed_kmh": 200.0,
    "rms_lateral_acceleration": {"centre": 0.0818, "front": 0.1505, "rear": 0.1233},
    "critical_point": "front", "max_abs_Y_Q": 0.141,
    "comfort": {"centre": {"wd_rms": 0.0586, "sperling_wz": 1.98}},
    "warnings": ["flange contact after the transient <b>"],
    "long_list": list(range(100)),
}


def test_every_summary_leaf_and_the_provenance_are_on_the_page():
    page = render_report(SUMMARY, kind="run", folder_name="ref-1", scene_text="name: ref\n")
    for key, _value in flatten({k: v for k, v in SUMMARY.items() if k not in ("warnings", "status")}):
        assert key.split(".")[-1] in page, key
    assert "abc123" in page and ">7<" in page and "0.1.0" in page
    assert "0.1505" in page and "1.98" in page
    assert "100 values, 0 … 99" in page  # a long list is summarised, not dumped


def test_text_from_the_summary_and_the_scene_is_escaped():
    page = render_report(SUMMARY, kind="run", folder_name="<x>", scene_text="name: '<script>alert(1)</script>'")
    assert "<script>" not in page
    assert "&lt;script&gt;" in page and "&lt;b&gt;" in page and "&lt;x&gt;" in page


def test_status_other_than_ok_is_marked():
    page = render_report({"status": "failed", "message": "diverged at 3.1 s"}, kind="run", folder_name="f")
    assert 'class="status-bad"' in page and "diverged at 3.1 s" in page


def test_folder_page_embeds_every_png_and_lists_the_other_files(tmp_path):
    (tmp_path / "a.png").write_bytes(_png(40, 30))
    (tmp_path / "b.png").write_bytes(_png(20, 10))
    (tmp_path / "scene.yaml").write_text("name: ref\n")
    (tmp_path / "timeseries.parquet").write_bytes(b"x")
    (tmp_path / ".mbsrail.lock").write_text("1")
    page = page_for_folder(tmp_path, SUMMARY, kind="run")
    assert page.count("data:image/png;base64,") == 2
    assert "timeseries.parquet" in page and ".mbsrail.lock" not in page
    assert "name: ref" in page


@pytest.mark.slow
def test_report_opens_in_a_browser_without_a_server(tmp_path):
    (tmp_path / "floor_acceleration.png").write_bytes(_png(320, 200))
    (tmp_path / "scene.yaml").write_text("name: ref\n")
    page = page_for_folder(tmp_path, SUMMARY, kind="run", replay=f"mbsrail replay {tmp_path}/run.mcap")
    (tmp_path / "report.html").write_text(page)
    with browser(1200, 900) as dt:
        open_page(dt, (tmp_path / "report.html").as_uri())
        title = dt.evaluate("document.title")
        sizes = dt.evaluate("Array.from(document.images).map(i => [i.complete, i.naturalWidth, i.naturalHeight])")
        links = dt.evaluate("Array.from(document.querySelectorAll('a[href^=\"#\"]')).map(a => a.getAttribute('href'))")
        missing = dt.evaluate("Array.from(document.querySelectorAll('a[href^=\"#\"]'))"
                              ".filter(a => !document.getElementById(a.getAttribute('href').slice(1))).length")
        status = dt.evaluate("document.getElementById('status').textContent")
        resources = dt.evaluate("performance.getEntriesByType('resource').length")
    assert title == "mbsrail run: ref"
    assert sizes == [[True, 320, 200]]
    assert len(links) >= 5 and missing == 0, links
    assert status == "ok"
    assert resources == 0, "the page fetched something: it must be self-contained"


def test_page_for_folder_needs_no_figures(tmp_path):
    page = page_for_folder(Path(tmp_path), {"status": "ok"}, kind="geometry")
    assert "<h2 id=\"s-figures\">" not in page and "mbsrail geometry" in page


# every command's folder holds its report.html, written before summary.json and listed in it
ROOT = Path(__file__).resolve().parents[2]
REF = str(ROOT / "scenes" / "ref.yaml")
SHORT = ["--set", "simulation.duration=2", "--set", "simulation.transient=0.5"]
COMMANDS = {
    "run": ("mbsrail.run", [REF, "--set", "simulation.engine=reference", *SHORT]),
    "run-frequency": ("mbsrail.run", [REF, "--set", "simulation.engine=frequency"]),
    "stability": ("mbsrail.commands.stability", [REF, "--modes"]),
    "study": ("mbsrail.commands.study", [str(ROOT / "scenes" / "studies" / "tiny.yaml"), "--set", "engine=frequency"]),
}


@pytest.mark.parametrize("case", sorted(COMMANDS))
def test_every_command_folder_has_its_report(case, tmp_path):
    from _cli import invoke_module

    module, args = COMMANDS[case]
    out = tmp_path / "out"
    code, _, err = invoke_module(module, [*args, "--out", str(out), "--quiet"])
    assert code == 0 and "Traceback" not in err, err[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    page = (out / "report.html").read_text()
    listed = summary.get("files", {}).get("report") or summary.get("report")
    assert listed == "report.html"
    assert (out / "report.html").stat().st_mtime_ns <= (out / "summary.json").stat().st_mtime_ns
    assert page.startswith("<!DOCTYPE html>") and "</html>" in page
    assert f'<span class="status-ok" id="status">{summary["status"]}</span>' in page
    if case.startswith("run"):  # the headline numbers of the summary on the page, as printed there
        assert f"{summary['rms_lateral_acceleration']['front']:.6g}" in page
        assert page.count("data:image/png;base64,") >= 1
    if case == "run":
        assert "mbsrail replay" in page
