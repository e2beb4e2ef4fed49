"""The documentation site (mkdocs.yml, docs/): the scene reference generated from the schema is
complete, and the built site renders in headless Chromium (title, figures, internal links).

The browser test needs ``chromium`` (``.ci/run`` installs it): in CI (CI=true) a missing browser
fails the test, elsewhere it skips (tests/browser.py). ``MBSRAIL_KEEP_SCREENSHOT=DIR`` keeps the screenshots.
"""
from __future__ import annotations

import html
import json
import os
import re
import subprocess
import sys
import urllib.parse
from pathlib import Path

import pytest
from browser import browser, open_page
from pydantic import Field

from mbsrail.scene.schema import Scene, Strict

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools"))
import gen_scene_reference as ref  # noqa: E402
import notebooks  # noqa: E402, F401  # sets the session id the site build executes the notebooks under


def _leaf_paths(model, prefix=""):
    """Leaf keys by walking pydantic's JSON schema: a second route to the same set of keys."""
    schema = model.model_json_schema()
    defs = schema.get("$defs", {})

    def walk(node, prefix):
        for name, prop in node.get("properties", {}).items():
            target = prop
            for branch in [prop, *prop.get("anyOf", []), *prop.get("allOf", [])]:
                if "$ref" in branch:
                    target = defs[branch["$ref"].rpartition("/")[2]]
            if "properties" in target:
                yield from walk(target, f"{prefix}{name}.")
            else:
                yield f"{prefix}{name}"

    return sorted(walk(schema, prefix))


def test_every_scene_key_has_a_description_and_numbers_a_unit():
    keys = ref.keys()
    assert sorted(k.path for k in keys) == _leaf_paths(Scene)
    missing = [k.path for k in keys if not k.description]
    assert not missing, f"scene keys without a description in mbsrail/scene/schema.py: {missing}"
    no_unit = [k.path for k in keys if k.numeric and not k.unit]
    assert not no_unit, f"numeric scene keys without a [unit] in their description: {no_unit}"


def test_the_check_catches_a_key_without_description_or_unit():
    class Probe(Strict):
        speed: float = Field(1.0, ge=0, description="a speed")       # no unit
        label: str = "x"                                              # no description
        mass: float = Field(1.0, ge=0, description="a mass [kg]")

    got = {k.path: k for k in ref.keys(Probe)}
    assert got["speed"].numeric and got["speed"].unit is None
    assert got["label"].description == "" and not got["label"].numeric
    assert got["mass"].unit == "kg" and got["mass"].description == "a mass"


def test_reference_page_lists_every_key_with_unit_range_and_default():
    page = ref.render()
    for k in ref.keys():
        row = next((line for line in page.splitlines() if line.startswith(f"| `{k.path}` |")), None)
        assert row is not None, k.path
        if k.unit:
            assert f"| {k.unit} |" in row
    # spot values straight from the schema, not from the generator
    row = next(line for line in page.splitlines() if line.startswith("| `vehicle.k_yc` |"))
    field = Scene.model_fields["vehicle"].annotation.model_fields["k_yc"]
    assert f"`{json.dumps(field.default)}`" in row and "| N/m |" in row and "0 to 1e+10" in row


# --------------------------------------------------------------------------------------------
# the built site in a browser


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site")
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)], cwd=ROOT,
                          capture_output=True, text=True, env=dict(os.environ, NO_MKDOCS_2_WARNING="1"))
    assert proc.returncode == 0, proc.stderr[-4000:]
    return out


PAGE_STATE = """({
  title: document.title,
  h1: (document.querySelector('article h1') || {}).textContent || '',
  images: [...document.querySelectorAll('article img')].map(i => [i.src, i.complete, i.naturalWidth]),
  links: [...document.querySelectorAll('a[href]')].map(a => a.href),
})"""


def _ids(page: Path) -> set[str]:
    return {html.unescape(m) for m in re.findall(r'\bid="([^"]+)"', page.read_text(encoding="utf-8"))}


def _broken_links(links: list[str], site: Path) -> list[str]:
    broken = []
    for link in links:
        url = urllib.parse.urlsplit(link)
        if url.scheme != "file":
            continue  # external links (the theme's) are not the site's to check
        target = Path(urllib.parse.unquote(url.path))
        if site.resolve() not in target.resolve().parents and target.resolve() != site.resolve():
            broken.append(f"{link} (outside the site)")
        elif target.is_dir():
            target = target / "index.html"
        if not target.is_file():
            broken.append(link)
        elif url.fragment and target.suffix == ".html" and urllib.parse.unquote(url.fragment) not in _ids(target):
            broken.append(f"{link} (no such anchor)")
    return broken


@pytest.mark.slow
def test_site_front_page_and_a_guide_page_render(site):
    keep = os.environ.get("MBSRAIL_KEEP_SCREENSHOT")
    notebook = "Modes, root locus and critical speed of a modified vehicle"  # an executed example notebook
    pages = {"index.html": ("mbsrail", "mbsrail", "figures/floor_acceleration.png"),
             "guide/profiles.html": ("Profiles and contact geometry - mbsrail",
                                     "Wheel/rail profiles and contact geometry", "figures/delta_r.png"),
             "notebooks/stability.html": ("Modes, root locus, critical speed - mbsrail", notebook,
                                          "notebooks/stability_files/stability_4_0.png")}
    with browser(1280, 900) as dt:
        for name, (title, h1, figure) in pages.items():
            open_page(dt, (site / name).resolve().as_uri())
            state = dt.evaluate(PAGE_STATE)
            assert state["title"] == title
            assert state["h1"].strip().rstrip("¶").strip() == h1
            drawn = [src for src, complete, width in state["images"] if complete and width > 100]
            assert any(src.endswith(f"/{figure}") for src in drawn), state["images"]
            assert len(drawn) == len(state["images"]), f"images that did not load: {state['images']}"
            internal = [u for u in state["links"] if u.startswith("file:")]
            assert len(internal) > 10, state["links"]  # the navigation at least
            assert not _broken_links(state["links"], site), _broken_links(state["links"], site)
            if keep:  # copies to look at
                Path(keep).mkdir(parents=True, exist_ok=True)
                (Path(keep) / (name.replace("/", "_") + ".png")).write_bytes(dt.screenshot())
