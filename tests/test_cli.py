"""The command line: real runs through Typer's test runner, and exit code 2 on bad input."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import trimesh
import typer
from typer.testing import CliRunner

from cams.errors import GoalError, OutputFileError
from cli._console import print_error
from cli._options import ThreadsOpt, WorkersOpt
from cli.main import app, main, problems_of

runner = CliRunner()


def test_inspect_on_the_built_in_meshes_reports_every_part():
    result = runner.invoke(app, ["geometry", "inspect", "--points", "2000", "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    names = [m["mesh"] for m in report["meshes"]]
    assert names == ["laptop_base", "laptop_keys", "laptop_top", "laptop_screen", "laptop_hinge"]
    base = report["meshes"][0]
    assert base["closed"] and base["sign_agreement"] == 1.0
    assert 0 < base["pseudonormal_inside_share"] < 1


def test_inspect_is_deterministic_for_a_seed(tmp_path):
    path = tmp_path / "box.stl"
    trimesh.creation.box(extents=[0.1, 0.2, 0.3]).export(path)
    runs = [
        json.loads(
            runner.invoke(
                app, ["geometry", "inspect", str(path), "--points", "500", "--json", "--seed", "3"]
            ).stdout
        )
        for _ in range(2)
    ]
    for run in runs:
        for row in run["meshes"]:
            for timing in ("pseudonormal_points_per_s", "winding_points_per_s"):
                row.pop(timing)
            for timing in ("build_seconds", "winding_tree_seconds"):
                row.pop(timing)
    assert runs[0] == runs[1]
    # A box with half the points inside its 20%-padded bounding box and half near it.
    assert 0.2 < runs[0]["meshes"][0]["pseudonormal_inside_share"] < 0.6


def test_inspect_table_output():
    result = runner.invoke(app, ["geometry", "inspect", "--points", "500"])
    assert result.exit_code == 0
    assert "laptop_base" in result.stdout and "Signed distance" in result.stdout
    assert "Engine build" in result.stdout and "WN tree MiB" in result.stdout


def test_inspect_reports_the_build_time_and_memory_of_mesh_and_winding_tree(tmp_path):
    path = tmp_path / "torus.ply"
    trimesh.creation.torus(0.1, 0.03, major_sections=64, minor_sections=32).export(path)
    result = runner.invoke(app, ["geometry", "inspect", str(path), "--points", "500", "--json"])
    assert result.exit_code == 0, result.output
    (row,) = json.loads(result.stdout)["meshes"]
    assert row["faces"] == 4096
    assert row["build_seconds"] > 0 and row["winding_tree_seconds"] > 0
    # The engine's heap: under 200 bytes per face for the mesh, the tree on top of it.
    assert 100 * row["faces"] < row["mesh_bytes"] < 200 * row["faces"]
    assert row["winding_tree_bytes"] > 0


def _run_main(monkeypatch, capsys, args):
    monkeypatch.setattr("sys.argv", ["cams", *args])
    try:
        main()
    except SystemExit as exit_:
        return exit_.code, capsys.readouterr()
    return 0, capsys.readouterr()


def test_a_missing_file_is_one_sentence_and_exit_code_2(monkeypatch, capsys, tmp_path):
    code, captured = _run_main(
        monkeypatch, capsys, ["geometry", "inspect", str(tmp_path / "none.stl")]
    )
    assert code == 2
    assert "Error: no mesh file at" in captured.err
    assert "Traceback" not in captured.err


def test_an_invalid_mesh_file_is_exit_code_2(monkeypatch, capsys, tmp_path):
    bad = tmp_path / "flat.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n")
    code, captured = _run_main(monkeypatch, capsys, ["geometry", "inspect", str(bad)])
    assert code == 2
    assert "Error:" in captured.err and "Traceback" not in captured.err


def test_bad_options_are_usage_errors(monkeypatch, capsys):
    code, captured = _run_main(monkeypatch, capsys, ["geometry", "inspect", "--points", "0"])
    assert code == 2
    assert "--points" in captured.err


def test_hand_inspect_builtin_and_picture(tmp_path):
    png = tmp_path / "hand.png"
    result = runner.invoke(app, ["hand", "inspect", "--side", "left", "--png", str(png)])
    assert result.exit_code == 0, result.output
    assert "built-in hand (left)" in result.stdout and "1,630" in result.stdout
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_hand_inspect_mano_from_a_folder(tmp_path):
    import pickle

    from test_hand_mano import mano_arrays

    with open(tmp_path / "MANO_RIGHT.pkl", "wb") as f:
        pickle.dump(mano_arrays(0), f, protocol=2)
    result = runner.invoke(app, ["hand", "inspect", "--model", "mano", "--mano-dir", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert "MANO hand (right)" in result.stdout


def test_hand_inspect_without_mano_says_where_to_get_it(monkeypatch, capsys):
    monkeypatch.delenv("CAMS_MANO_DIR", raising=False)
    code, captured = _run_main(monkeypatch, capsys, ["hand", "inspect", "--model", "mano"])
    assert code == 2
    assert "mano.is.tue.mpg.de" in captured.err and "built-in hand works" in captured.err


def test_object_render_writes_one_view_per_state(tmp_path):
    out = tmp_path / "laptop.png"
    result = runner.invoke(app, ["object", "render", "laptop:3", "--out", str(out), "--size", "96"])
    assert result.exit_code == 0, result.output
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width = int.from_bytes(data[16:20], "big")
    assert width == 3 * 96 + 4 * 6  # start, approach, open, with the sheet's gaps


def test_object_render_of_a_fixture_with_a_goal_file(tmp_path):
    goals = tmp_path / "goals.json"
    goals.write_text(
        '{"stages": [{"name": "open", "frames": 5, "end": {"joints": {"lid_hinge": 1.2}}}]}'
    )
    urdf = "tests/fixtures/objects/metaworld_laptop/metaworld_laptop.urdf"
    out = tmp_path / "mw.png"
    result = runner.invoke(
        app, ["object", "render", urdf, "--goals", str(goals), "--out", str(out)]
    )
    assert result.exit_code == 0, result.output
    assert out.is_file()


def test_object_render_bad_input_is_exit_code_2(monkeypatch, capsys, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"stages": [{"name": "x", "frames": 0, "end": {"joints": {"lid": 9}}}]}')
    code, captured = _run_main(
        monkeypatch, capsys, ["object", "render", "laptop", "--goals", str(bad)]
    )
    assert code == 2
    assert (
        "frames must be a positive integer" in captured.err
        and "unknown joint 'lid'" in captured.err
    )
    code, captured = _run_main(monkeypatch, capsys, ["object", "render", "toaster.glb"])
    assert code == 2 and "no mesh file" in captured.err
    code, captured = _run_main(monkeypatch, capsys, ["object", "render", "laptop:x"])
    assert code == 2 and "seed" in captured.err
    assert not list(tmp_path.glob("*.png"))  # nothing half-written


def _urdf_named(folder: Path, file_name: str, robot_name: str) -> Path:
    """A one-link kettle URDF ``folder/file_name`` whose robot is called ``robot_name``."""
    folder.mkdir(parents=True, exist_ok=True)
    trimesh.creation.box(extents=[0.1, 0.1, 0.1]).export(folder / "a.obj")
    path = folder / file_name
    path.write_text(
        f'<robot name="{robot_name}"><cams category="kettle"/><link name="body"><visual>'
        '<geometry><mesh filename="a.obj"/></geometry></visual></link></robot>'
    )
    return path


def test_object_render_names_its_png_after_the_input_not_its_contents(
    monkeypatch, capsys, tmp_path
):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    urdf = _urdf_named(tmp_path / "in" / "deep", "thing.urdf", "other_name")
    code, captured = _run_main(monkeypatch, capsys, ["object", "render", str(urdf)])
    assert code == 0, captured.err
    assert sorted(p.name for p in work.iterdir()) == ["thing.png"]  # here, not beside the URDF
    code, captured = _run_main(monkeypatch, capsys, ["object", "render", "laptop:2"])
    assert code == 0, captured.err and (work / "laptop_2.png").is_file()
    # A robot name that is a path is refused; nothing is written anywhere.
    for name in ("../escaped/owned", str(tmp_path / "abs_owned")):
        hostile = _urdf_named(tmp_path / "hostile", "h.urdf", name)
        code, captured = _run_main(monkeypatch, capsys, ["object", "render", str(hostile)])
        assert code == 2 and "robot name" in captured.err and "Traceback" not in captured.err
    assert sorted(p.name for p in work.iterdir()) == ["laptop_2.png", "thing.png"]
    assert not list(tmp_path.rglob("owned*")) and not list(tmp_path.rglob("abs_owned*"))


def test_object_render_of_a_mesh_takes_its_category(monkeypatch, capsys, tmp_path):
    monkeypatch.chdir(tmp_path)
    trimesh.creation.icosphere(radius=0.05).export(tmp_path / "ball.stl")
    code, captured = _run_main(monkeypatch, capsys, ["object", "render", "ball.stl"])
    assert code == 2 and "bucket, kettle, laptop, pliers, scissors" in captured.err
    assert "--category" in captured.err and not (tmp_path / "ball.png").exists()
    args = ["object", "render", "ball.stl", "--category", "kettle", "--size", "64"]
    code, captured = _run_main(monkeypatch, capsys, args)
    assert code == 0, captured.err and (tmp_path / "ball.png").is_file()
    code, captured = _run_main(monkeypatch, capsys, [*args[:3], "--category", "toaster"])
    assert code == 2 and "unknown category 'toaster'" in captured.err


def test_the_category_option_lists_every_category():
    from cams.objects import CATEGORIES

    result = runner.invoke(app, ["object", "render", "--help"], terminal_width=200)
    assert all(category in result.output for category in CATEGORIES)


def test_object_render_prints_file_names_literally(monkeypatch, capsys, tmp_path):
    # rich would drop "[blink]" and choke on "[/b]"; "a[/b]..." is the file "b]..." in "a[".
    monkeypatch.chdir(tmp_path)
    (tmp_path / "a[").mkdir()
    trimesh.creation.box(extents=[0.1, 0.1, 0.1]).export(tmp_path / "a[" / "b]x[blink]y.stl")
    out = "a[/b]out[blink].png"
    args = ["object", "render", "a[/b]x[blink]y.stl", "--category", "kettle", "--size", "64"]
    code, captured = _run_main(monkeypatch, capsys, [*args, "--out", out])
    assert code == 0, captured.err
    assert (
        f"wrote {out} (start, approach, lift and move, put down)" in captured.err
        and (tmp_path / out).is_file()
    )
    code, captured = _run_main(monkeypatch, capsys, args)
    assert code == 0, captured.err
    assert "wrote b]x[blink]y.png (start, approach, lift and move, put down)" in captured.err


def test_object_render_finds_ros_packages(monkeypatch, capsys, tmp_path):
    monkeypatch.chdir(tmp_path)
    package = tmp_path / "downloaded-main"
    urdf = _urdf_named(package / "urdf", "x.urdf", "x")
    (package / "meshes").mkdir()
    (package / "urdf" / "a.obj").rename(package / "meshes" / "a.obj")
    urdf.write_text(urdf.read_text().replace('"a.obj"', '"package://my_robot/meshes/a.obj"'))
    code, captured = _run_main(monkeypatch, capsys, ["object", "render", str(urdf)])
    assert code == 2 and "package://my_robot/" in captured.err and "--package-dir" in captured.err
    args = ["object", "render", str(urdf), "--package-dir", str(package), "--size", "64"]
    code, captured = _run_main(monkeypatch, capsys, args)
    assert code == 0, captured.err and (tmp_path / "x.png").is_file()


def test_object_render_refuses_odd_seeds_in_one_sentence(monkeypatch, capsys):
    for spec in ("laptop:²", "laptop:1" + "0" * 5000):
        code, captured = _run_main(monkeypatch, capsys, ["object", "render", spec])
        assert code == 2 and "whole number" in captured.err and "Traceback" not in captured.err


def test_a_long_goal_file_wraps_the_contact_sheet(tmp_path):
    from cli.objects import SHEET_COLUMNS

    goals = tmp_path / "goals.json"
    goals.write_text(json.dumps({"stages": [{"name": f"s{k}", "frames": 1} for k in range(9)]}))
    out = tmp_path / "sheet.png"
    args = ["object", "render", "kettle", "--goals", str(goals), "--out", str(out)]
    result = runner.invoke(app, [*args, "--size", "64"])
    assert result.exit_code == 0, result.output
    data = out.read_bytes()
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert (width, height) == (SHEET_COLUMNS * 64 + (SHEET_COLUMNS + 1) * 6, 2 * 64 + 3 * 6)


# --- How errors are printed: literal text, one line per problem, the right exit code --------


def _error_lines(err: str) -> list[str]:
    return [line for line in err.splitlines() if line.startswith("Error:")]


def test_file_names_are_printed_literally_not_as_markup(monkeypatch, capsys, tmp_path):
    # rich markup in a file name used to crash the printer ([/b]) or vanish ([blink]).
    missing = tmp_path / "a[/b]x[blink]y.obj"
    code, captured = _run_main(monkeypatch, capsys, ["geometry", "inspect", str(missing)])
    assert code == 2, captured.err
    assert _error_lines(captured.err) == [f"Error: no mesh file at {str(missing)!r}"]
    (tmp_path / "b[").mkdir()
    garbage = tmp_path / "b[/i][bold].obj"  # the file "i][bold].obj" in the folder "b["
    garbage.write_bytes(b"\x00\x01 not a mesh")
    code, captured = _run_main(monkeypatch, capsys, ["geometry", "inspect", str(garbage)])
    assert code == 2, captured.err
    assert len(_error_lines(captured.err)) == 1 and "b[/i][bold].obj" in captured.err
    assert "Traceback" not in captured.err


def test_a_problem_stays_one_literal_line(capsys):
    print_error("two\nlines, an escape \x1b[2J and [red]markup[/red] " + "x" * 200)
    err = capsys.readouterr().err
    assert err == "Error: two\\nlines, an escape \\x1b[2J and [red]markup[/red] " + "x" * 200 + "\n"


def test_every_goal_problem_is_one_line(monkeypatch, capsys, tmp_path):
    goals = tmp_path / "goals.json"
    goals.write_text('{"stages": [{"name": "x", "frames": 0, "end": {"joints": {"lid": 9}}}]}')
    code, captured = _run_main(
        monkeypatch, capsys, ["object", "render", "laptop", "--goals", str(goals)]
    )
    assert code == 2
    assert len(_error_lines(captured.err)) >= 2  # frames, and the unknown joint


def test_an_unwritable_output_is_one_sentence_and_exit_2(monkeypatch, capsys, tmp_path):
    # --png naming a folder: the atomic writer's OutputFileError, no temporary file left.
    code, captured = _run_main(monkeypatch, capsys, ["hand", "inspect", "--png", str(tmp_path)])
    assert code == 2, captured.err
    assert len(_error_lines(captured.err)) == 1 and str(tmp_path) in captured.err
    assert "Traceback" not in captured.err and list(tmp_path.iterdir()) == []


def _raise_from_the_library(monkeypatch, error: BaseException) -> None:
    """Make `cams hand inspect` meet ``error`` where it calls its library."""

    def fail(*args, **kwargs):
        raise error

    monkeypatch.setattr("cams.hand.create_hand_model", fail)


def test_out_of_memory_is_one_sentence_and_exit_2(monkeypatch, capsys):
    _raise_from_the_library(monkeypatch, MemoryError("cannot allocate 8.0 GiB for 1e9 points"))
    code, captured = _run_main(monkeypatch, capsys, ["hand", "inspect"])
    assert code == 2
    assert _error_lines(captured.err) == [
        "Error: not enough memory for this input (cannot allocate 8.0 GiB for 1e9 points); "
        "give a smaller one"
    ]
    assert "Traceback" not in captured.err


def test_ctrl_c_in_a_command_is_one_line_and_exit_130(monkeypatch, capsys):
    _raise_from_the_library(monkeypatch, KeyboardInterrupt())
    code, captured = _run_main(monkeypatch, capsys, ["hand", "inspect"])
    assert code == 130
    assert captured.err == "Interrupted.\n"


def test_cams_debug_shows_the_traceback(monkeypatch, capsys, tmp_path):
    monkeypatch.setenv("CAMS_DEBUG", "1")
    monkeypatch.setattr("sys.argv", ["cams", "geometry", "inspect", str(tmp_path / "none.stl")])
    with pytest.raises(FileNotFoundError, match="no mesh file"):
        main()
    _raise_from_the_library(monkeypatch, KeyboardInterrupt())
    code, captured = _run_main(monkeypatch, capsys, ["hand", "inspect"])
    assert code == 130
    assert "Traceback" in captured.err and captured.err.endswith("Interrupted.\n")


def test_a_real_sigint_is_one_line_and_exit_130():
    # A real Ctrl-C in the middle of a long command. The child loads its libraries before it
    # says it is ready: trimesh swallows a KeyboardInterrupt raised while it is being imported.
    code = (
        "import sys, torch, trimesh\n"
        "import cams.geometry\n"
        "from cli.main import main\n"
        "sys.argv = ['cams', 'geometry', 'inspect', '--points', '2000000']\n"
        "print('ready', flush=True)\n"
        "main()\n"
    )
    child = subprocess.Popen(
        [sys.executable, "-c", code],
        cwd=Path(__file__).resolve().parent.parent,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert child.stdout is not None and child.stdout.readline() == "ready\n"
        time.sleep(0.5)  # into the command: parsing takes milliseconds, the command seconds
        child.send_signal(signal.SIGINT)
        _, err = child.communicate(timeout=120)
    finally:
        child.kill()
    assert child.returncode == 130, err
    assert err.strip().splitlines()[-1] == "Interrupted." and "Traceback" not in err


def test_absurd_thread_counts_are_refused_by_the_parser(monkeypatch, capsys):
    for threads in ("99999999999999999999", "100000", "-1"):
        code, captured = _run_main(
            monkeypatch, capsys, ["geometry", "inspect", "--threads", threads]
        )
        assert code == 2, (threads, captured.err)
        assert "--threads" in captured.err and "Traceback" not in captured.err


def test_the_shared_count_options_have_a_range():
    probe = typer.Typer()

    @probe.command()
    def run(threads: ThreadsOpt = 0, workers: WorkersOpt = 0) -> None:
        print(threads, workers)

    assert runner.invoke(probe, ["--threads", "2", "--workers", "3"]).stdout == "2 3\n"
    for option in ("--threads", "--workers"):
        for count in ("99999999999999999999", "100000", "-1"):
            result = runner.invoke(probe, [option, count])
            assert result.exit_code == 2 and option in result.output, (option, count)


def test_which_errors_are_the_users_and_which_are_bugs(tmp_path):
    assert problems_of(GoalError(["a", "b"])) == ["a", "b"]
    assert problems_of(OutputFileError("cannot write 'x.png': disk full")) == [
        "cannot write 'x.png': disk full"
    ]
    denied = PermissionError(13, "Permission denied", str(tmp_path / "m.obj"))
    assert problems_of(denied) == [f"Permission denied: {tmp_path / 'm.obj'}"]
    assert problems_of(IsADirectoryError(21, "Is a directory", str(tmp_path))) == [
        f"Is a directory: {tmp_path}"
    ]
    assert problems_of(ValueError("a bug")) is None  # a bug keeps its traceback
    assert problems_of(KeyError("a bug")) is None
