"""The command line: real runs through Typer's test runner, and exit code 2 on bad input."""

import json

import trimesh
from typer.testing import CliRunner

from cli.main import app, main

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
            row.pop("pseudonormal_points_per_s")
            row.pop("winding_points_per_s")
    assert runs[0] == runs[1]
    # A box with half the points inside its 20%-padded bounding box and half near it.
    assert 0.2 < runs[0]["meshes"][0]["pseudonormal_inside_share"] < 0.6


def test_inspect_table_output():
    result = runner.invoke(app, ["geometry", "inspect", "--points", "500"])
    assert result.exit_code == 0
    assert "laptop_base" in result.stdout and "Signed distance" in result.stdout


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
