"""``mbsrail examples`` and example names in ``mbsrail run``: listing, printing a path, copying,
and hostile input (exit code, a message naming the problem, never a traceback). The installed
wheel itself is checked by tools/check_wheel.py."""
from __future__ import annotations

import os
from pathlib import Path

import pytest
from _cli import invoke_module

from mbsrail.commands import examples as examples_cmd
from mbsrail.scene import examples
from mbsrail.scene.schema import load_scene, scene_hash

ROOT = Path(__file__).resolve().parents[2]
SCENES = ROOT / "scenes"
SHIPPED = sorted(p.relative_to(SCENES).as_posix() for p in SCENES.rglob("*.yaml"))


def run_examples(*args: str) -> tuple[int | str, str, str]:
    code, out, err = invoke_module("mbsrail.commands.examples", list(args))
    assert "Traceback" not in out + err
    return code, out, err


def test_checkout_uses_the_top_level_scenes_folder():
    assert examples.examples_root() == SCENES


def test_listing_names_every_shipped_file_with_its_command():
    code, out, _ = run_examples()
    assert code == 0
    names = [n.removesuffix(".yaml") for n in SHIPPED]
    assert sorted(examples.list_examples()) == sorted(names)
    for name in names:
        assert f"  {name} " in out
    assert "mbsrail run ref\n" in out
    assert "mbsrail study $(mbsrail examples studies/tiny)" in out
    assert "mbsrail design $(mbsrail examples designs/pareto)" in out


def test_name_prints_its_path_with_or_without_suffix():
    for arg in ("studies/tiny", "studies/tiny.yaml"):
        code, out, _ = run_examples(arg)
        assert code == 0 and Path(out.strip()) == SCENES / "studies" / "tiny.yaml"


def test_example_name_resolves_to_the_same_scene_as_its_path(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert scene_hash(load_scene(examples.resolve_scene("ref"))) == scene_hash(load_scene(SCENES / "ref.yaml"))
    (tmp_path / "ref").write_text("a file of the user's")  # an existing path always wins over a name
    assert examples.resolve_scene("ref") == "ref"
    assert examples.resolve_scene("no_such_example") == "no_such_example"
    assert examples.resolve_scene("../scenes/ref") == "../scenes/ref"  # only listed names, no paths below the root
    assert examples.resolve_scene("x" * 10000) == "x" * 10000  # too long a name for a path: the loader says so


def test_run_refuses_an_unknown_name_like_a_missing_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = invoke_module("mbsrail.run", ["no_such_example", "--quiet"])
    assert code == 2 and "not found" in err and "Traceback" not in out + err
    assert not (tmp_path / "logs").exists()


@pytest.mark.parametrize("args, phrase", [
    (["no_such_example"], "no example named 'no_such_example'"),
    (["../ref"], "no example named '../ref'"),
    (["x" * 5000], "more characters"),  # echoed clipped
    (["ref", "--copy", "somewhere"], "not allowed with"),
    (["--copy"], "expected one argument"),
    (["--frobnicate"], "unrecognized arguments"),
])
def test_hostile_arguments(args, phrase, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run_examples(*args)
    assert code == 2
    assert phrase in err
    assert not (tmp_path / "somewhere").exists()


def _tree(d: Path) -> list[str]:
    return sorted(p.relative_to(d).as_posix() for p in d.rglob("*") if p.is_file())


def test_copy_to_a_new_nested_folder_is_the_whole_tree_and_loads(tmp_path):
    target = tmp_path / "a" / "b" / "mine"
    code, out, _ = run_examples("--copy", str(target))
    assert code == 0 and f"copied {len(SHIPPED)} examples" in out
    assert _tree(target) == _tree(SCENES)
    assert (target / "ref.yaml").read_bytes() == (SCENES / "ref.yaml").read_bytes()
    assert os.listdir(target.parent) == ["mine"]  # no staging folder left beside it
    # the copy's relative references (base: ../ref.yaml) resolve inside the copy
    from mbsrail.studies.schema import load_study

    copied, shipped = (load_study(d / "studies" / "tiny.yaml").base_scene for d in (target, SCENES))
    assert scene_hash(copied) == scene_hash(shipped)


def test_copy_into_an_empty_existing_folder(tmp_path):
    code, _, _ = run_examples("--copy", str(tmp_path))
    assert code == 0 and _tree(tmp_path) == _tree(SCENES)


def _a_file(d: Path) -> Path:
    (d / "t").write_text("x")
    return d / "t"


def _a_full_folder(d: Path) -> Path:
    (d / "t").mkdir()
    (d / "t" / "keep.txt").write_text("mine")
    return d / "t"


def _a_dangling_link(d: Path) -> Path:
    (d / "t").symlink_to(d / "nowhere")
    return d / "t"


def _below_a_file(d: Path) -> Path:
    (d / "file").write_text("x")
    return d / "file" / "t"


@pytest.mark.parametrize("make, phrase", [
    (_a_file, "exists and is not a folder"),
    (_a_full_folder, "the folder is not empty"),
    (_a_dangling_link, "dangling symbolic link"),
    (_below_a_file, "is a file, not a folder"),
])
def test_copy_refuses_a_target_it_would_clobber(make, phrase, tmp_path):
    target = make(tmp_path)
    before = _tree(tmp_path)
    code, out, err = run_examples("--copy", str(target))
    assert code == 2 and phrase in err
    assert _tree(tmp_path) == before  # nothing written, nothing removed
    if target.exists() and target.is_dir():
        assert (target / "keep.txt").read_text() == "mine"


@pytest.mark.parametrize("name, phrase", [
    ("a" * 300, "cannot"),  # longer than a file name may be
    ("bad\x00name", "embedded null byte"),
])
def test_copy_refuses_an_unusable_path(name, phrase, tmp_path):
    code, out, err = run_examples("--copy", str(tmp_path / name))
    assert code == 2 and phrase in err
    assert os.listdir(tmp_path) == []


def test_interrupted_copy_leaves_nothing(tmp_path, monkeypatch):
    def interrupted(src, dst, **kw):  # Ctrl-C half-way through the copy
        Path(dst).mkdir(parents=True)
        (Path(dst) / "half.yaml").write_text("x")
        raise KeyboardInterrupt

    monkeypatch.setattr(examples_cmd.shutil, "copytree", interrupted)
    target = tmp_path / "t"
    code, out, err = run_examples("--copy", str(target))
    assert code == 130 and "interrupted" in err
    assert os.listdir(tmp_path) == []


def test_failed_copy_leaves_nothing(tmp_path, monkeypatch):
    def disk_full(src, dst, **kw):
        Path(dst).mkdir(parents=True)
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(examples_cmd.shutil, "copytree", disk_full)
    code, out, err = run_examples("--copy", str(tmp_path / "t"))
    assert code == 3 and "No space left on device" in err
    assert os.listdir(tmp_path) == []


def test_missing_examples_folder_is_reported(monkeypatch, tmp_path):
    monkeypatch.setattr(examples, "__file__", str(tmp_path / "pkg" / "examples.py"))
    code, out, err = run_examples()
    assert code == 3 and "the example scenes are missing" in err


def test_console_script_dispatches_examples(capsys):
    from mbsrail.commands import cli

    assert cli.main(["examples", "hunting"]) == 0
    assert Path(capsys.readouterr().out.strip()) == SCENES / "hunting.yaml"
    assert cli.main(["--help"]) == 0
    assert "examples" in capsys.readouterr().out


def _references(data, key=""):
    """(key, value) of every file reference in a scene, study or design mapping."""
    if isinstance(data, dict):
        for k, v in data.items():
            yield from _references(v, f"{key}.{k}" if key else k)
    elif isinstance(data, str) and key.rpartition(".")[2] in {"base", "wheel", "rail", "file"}:
        yield key, data


def test_every_file_an_example_refers_to_is_inside_the_shipped_tree():
    from mbsrail.scene.yamlio import load_file

    seen = 0
    for path in SCENES.rglob("*.yaml"):
        for key, value in _references(load_file(path)):
            if key.endswith(("wheel", "rail")) and value in ("S1002", "60E1", "UIC60"):
                continue  # built-in profiles
            target = (path.parent / value).resolve()
            assert target.is_file(), f"{path.relative_to(ROOT)}: {key} = {value} does not exist"
            assert SCENES.resolve() in target.parents, f"{path.relative_to(ROOT)}: {key} = {value} leaves scenes/"
            seen += 1
    assert seen >= 10  # the studies' and designs' base: ../ref.yaml at least
