"""The ``intervalws`` command line, called in-process through ``cli.main``."""

import base64
import io
import json
import re
import types

import numpy as np
import pytest

import intervalws as iw
from intervalws import cli, trajectory


def run(capsys, *argv):
    rc = cli.main(list(argv))
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def embedded_pngs(page):
    return [base64.b64decode(b) for b in
            re.findall(r"src='data:image/png;base64,([A-Za-z0-9+/=]+)'", page)]


def decode_png(data):
    from matplotlib.image import imread
    return imread(io.BytesIO(data), format="png")


# -- end to end ---------------------------------------------------------------------------------

@pytest.mark.slow
def test_map_orthoglide_report_and_json(capsys, tmp_path):
    out = tmp_path / "report"
    npz = tmp_path / "ws.npz"
    rc, stdout, err = run(capsys, "map", "orthoglide", "--eps", "0.5", "--out", str(out),
                          "--save", str(npz), "--json", "--no-progress")
    assert rc == 0, err
    printed = json.loads(stdout)

    page = (out / "index.html").read_text(encoding="utf-8")
    pngs = embedded_pngs(page)
    assert len(pngs) >= 4
    for data in pngs:
        img = decode_png(data)
        assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100
        assert img[..., :3].std() > 0.05            # not blank
    # self-contained: no reference to other files
    assert not re.search(r"src=['\"](?!data:)", page)
    for text in ("orthoglide", "det A", "det B", "undecided", "certified", "complete"):
        assert text in page

    s = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert s == printed
    ws = iw.Paving.load(npz)
    assert s["model"] == "orthoglide" and s["kind"] == "workspace"
    assert s["parameters"] == {"L": "2"}
    assert s["eps_requested"] == 0.5
    assert s["run_status"] == "complete" and s["complete"] is True
    assert s["boxes"] == len(ws)
    for name in ("inside", "outside", "undecided", "pending"):
        assert s["volumes"][name] == pytest.approx(ws.volume(name), rel=1e-12, abs=1e-12)
    assert s["counts"] == pytest.approx({str(k): v for k, v in ws.counts().items()})
    assert s["volumes"]["total"] == pytest.approx(64.0)
    assert sum(r["volume"] for r in s["classes"]) == pytest.approx(64.0)
    for pkg in ("intervalws", "numpy", "numba", "sympy"):
        assert s["versions"][pkg]
    assert s["timings"]["elapsed_s"] > 0
    assert s["model_info"]["det_B"].startswith("-8*")


def _has_colour(img, hex_colour, min_pixels=50):
    rgb = np.array([int(hex_colour[i:i + 2], 16) for i in (1, 3, 5)]) / 255.0
    close = np.all(np.abs(img[..., :3] - rgb) < 0.02, axis=-1)
    return int(close.sum()) >= min_pixels


def test_map_joint_slice_with_cusps(capsys, tmp_path):
    """``--cusps``: the 6 certified cusps of the 3-RPR slice rho1 = 14.98 are printed, in
    summary.json and drawn on the count figure (its caption says so)."""
    out = tmp_path / "cusps"
    rc, stdout, err = run(capsys, "map", "3rpr", "--space", "joint", "--slice", "rho1=14.98",
                          "--eps", "1", "--cusps", "--out", str(out), "--no-progress")
    assert rc == 0, err
    assert "6 certified cusps in the paved box (complete)" in stdout
    s = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert s["cusps"]["count"] == 6 and s["cusps"]["complete"] is True
    assert "6 certified cusps" in s["figures"][0]["caption"]
    v = s["cusps"]["variables"]
    lo, hi = np.array(s["cusps"]["lower"]), np.array(s["cusps"]["upper"])
    assert lo.shape == (6, len(v)) and np.all(hi - lo <= 1e-9)
    # distinct points of the paved box (the oracle check of these 6 is tests/test_cusps.py)
    r = lo[:, [v.index("rho2"), v.index("rho3")]]
    assert np.all((r > 0.5) & (r < 32))
    assert min(np.abs(r[i] - r[j]).max() for i in range(6) for j in range(i)) > 1e-3


@pytest.mark.slow
def test_map_3rpr_joint_slice_draws_0_2_4_6(capsys, tmp_path):
    """``intervalws map 3rpr --space joint --slice rho1=14.98`` at its default resolution,
    on the part rho2 in [9.5, 13.5], rho3 in [14, 18] of the slice where the four counts
    meet (the whole slice, drawn in the README, takes minutes): the summary holds certified
    areas of 0, 2, 4 and 6 DKP solutions and the count figure shows each colour."""
    from intervalws.plotting import count_color
    out = tmp_path / "out3"
    rc, stdout, err = run(capsys, "map", "3rpr", "--space", "joint", "--slice", "rho1=14.98",
                          "--box", "rho2=9.5:13.5", "rho3=14:18", "--out", str(out),
                          "--json", "--no-progress")
    assert rc == 0, err
    s = json.loads(stdout)
    assert s["eps_requested"] == pytest.approx(31.5 / 320)
    counts = {int(k): v for k, v in s["counts"].items()}
    for k in (0, 2, 4, 6):
        assert counts.get(k, 0) > 0.2, counts
    page = (out / "index.html").read_text(encoding="utf-8")
    img = decode_png((out / "fig1_count.png").read_bytes())
    for k in (0, 2, 4, 6):
        assert _has_colour(img, count_color(k)), k
    assert "rho2" in page and "rho3" in page


def test_default_eps_of_joint_maps():
    m = iw.load_model("3rpr")
    assert cli._default_eps(m, "pose") == 0.1
    assert cli._default_eps(m, "joint", {"rho1": "14.98"}) == pytest.approx(31.5 / 320)
    assert cli._default_eps(m, "joint", {}) == pytest.approx(31.5 / 50)


def test_map_human_table_incomplete_run(capsys):
    rc, out, err = run(capsys, "map", "orthoglide", "--eps", "0.5", "--max-boxes", "20",
                       "--no-progress")
    assert rc == 0, err
    assert "orthoglide: workspace over (x, y, z)" in out
    assert "max_boxes" in out and "pending" in out
    assert "stopped early" in out


# -- bad input: one line, exit code 2 ----------------------------------------------------------

def assert_one_line_error(rc, out, err):
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("intervalws: error: ")
    assert "Traceback" not in err


def test_unknown_model(capsys):
    rc, out, err = run(capsys, "map", "no_such_robot")
    assert_one_line_error(rc, out, err)
    assert "no_such_robot" in err and "orthoglide" in err      # lists the available ones


@pytest.mark.parametrize("text", [
    'name = "broken"\npose = ["x"\n',                                     # not TOML
    'name = "broken"\npose = ["x"]\njoints = ["q"]\nequations = ["x - q + w"]\n'
    '[bounds]\nx = [0, 1]\n[joint_limits]\nq = [0, 1]\n',                 # unknown symbol
])
def test_malformed_model_file(capsys, tmp_path, text):
    path = tmp_path / "broken.toml"
    path.write_text(text)
    for cmd in (["map", str(path), "--eps", "0.5"], ["show", str(path)]):
        rc, out, err = run(capsys, *cmd)
        assert_one_line_error(rc, out, err)
        assert "broken.toml" in err


@pytest.mark.parametrize("argv", [
    ["map", "orthoglide", "--eps", "-1"],
    ["map", "orthoglide", "--eps", "abc"],
    ["map", "orthoglide", "--space", "cartesian"],
    ["map", "orthoglide", "--slice", "z"],
    ["map", "orthoglide", "--slice", "q=1"],
    ["map", "orthoglide", "--slice", "z=9"],
    ["map", "3rpr", "--space", "joint", "--slice", "rho1=1", "rho1=2"],
    ["map", "3rpr", "--space", "joint", "--box", "rho2=5"],
    ["map", "3rpr", "--space", "joint", "--box", "rho2=6:5"],
    ["map", "3rpr", "--space", "joint", "--box", "rho2=a:5"],
    ["map", "3rpr", "--space", "joint", "--slice", "rho1=14.98", "--box", "rho1=1:2"],
    ["map", "3rpr", "--space", "joint", "--box", "rho2=1:2", "rho2=3:4"],
    ["show"],
    ["frobnicate"],
])
def test_bad_arguments(capsys, argv):
    rc, out, err = run(capsys, *argv)
    assert_one_line_error(rc, out, err)


def test_internal_error_one_line_and_debug(capsys, monkeypatch):
    def boom(args, out):
        raise RuntimeError("kernel exploded")
    monkeypatch.setitem(cli._COMMANDS, "models", boom)
    rc, out, err = run(capsys, "models")
    assert rc == 1
    assert err.splitlines() == ["intervalws: internal error: RuntimeError: kernel exploded",
                                "run with --debug for the traceback"]
    rc, out, err = run(capsys, "--debug", "models")
    assert rc == 1 and "Traceback" in err and "kernel exploded" in err
    rc, out, err = run(capsys, "models", "--debug")
    assert rc == 1 and "Traceback" in err


@pytest.mark.parametrize("argv", [
    ["accuracy", "orthoglide", "--pose", "x=t", "y=0", "z=0", "--error", "1e-5", "--k1", "1"],
    ["accuracy", "orthoglide", "--pose", "x=t", "x=1", "y=0", "z=0", "--error", "1e-5"],
    ["design", "rpr2prr_design", "--param", "b=1:2", "--param", "b=1:2", "--slice", "rho1=1"],
    ["design", "rpr2prr_design", "--param", "b=1:2", "--grid", "x"],
    ["path", "orthoglide", "--pose", "x=t", "x=1", "y=0", "z=0"],
    ["solve", "3rpr", "--joints", "rho1=14", "rho1=15", "rho2=16", "rho3=17"],
    ["solve", "3rpr", "--joints", "rho1=14", "rho9=15"],
    ["map", "orthoglide", "--eps", "0.5", "--export", "out.xyz"],
    ["path", "orthoglide", "--joints", "rho1=1+t/10", "rho2=1", "rho3=1"],   # no --start
    ["map", "orthoglide", "--eps", "0.5", "--cusps"],                     # not a joint map
    ["map", "3rpr", "--space", "joint", "--eps", "8", "--cusps"],         # 3 free joints
])
def test_bad_input_of_each_command_exits_2(capsys, argv):
    rc, out, err = run(capsys, *argv)
    assert_one_line_error(rc, out, err)


def test_input_error_is_a_value_error():
    from intervalws.errors import CodegenError, InputError, ModelError
    assert issubclass(InputError, ValueError) and issubclass(ModelError, ValueError)
    assert issubclass(CodegenError, ValueError)


@pytest.mark.parametrize("error", [RuntimeError("kernel exploded"),
                                   ValueError("a bug, not bad input"), KeyError("x")])
def test_internal_error_in_a_command_exits_1(capsys, monkeypatch, error):
    # a fault injected in what the command calls: exit 1, whatever its type (a plain
    # ValueError is not bad input: only ModelError and InputError exit 2)
    import importlib

    def boom(*args, **kwargs):
        raise error
    monkeypatch.setattr(importlib.import_module("intervalws.maps"), "map_workspace", boom)
    monkeypatch.setattr(importlib.import_module("intervalws.points"), "solve_dkp", boom)
    for argv in (["map", "orthoglide", "--eps", "0.5"],
                 ["solve", "3rpr", "--joints", "rho1=14.98", "rho2=16", "rho3=17"]):
        rc, out, err = run(capsys, *argv)
        assert rc == 1, err
        lines = err.strip().splitlines()
        assert lines[0].startswith(f"intervalws: internal error: {type(error).__name__}")
        assert lines[1:] == ["run with --debug for the traceback"]


def test_internal_errors_of_accuracy_and_design_exit_1(capsys, monkeypatch):
    import importlib

    def boom(*args, **kwargs):
        raise ValueError("injected fault")
    # the modules (the package re-exports a function named accuracy)
    monkeypatch.setattr(importlib.import_module("intervalws.accuracy"), "accuracy", boom)
    monkeypatch.setattr(importlib.import_module("intervalws.design"), "design_map", boom)
    rc, out, err = run(capsys, "accuracy", "orthoglide", "--pose", "x=t/2", "y=0", "z=0",
                       "--error", "1e-5")
    assert rc == 1 and "internal error: ValueError: injected fault" in err
    rc, out, err = run(capsys, "design", "rpr2prr_design", "--param", "b=1:2",
                       "--slice", "rho1=1")
    assert rc == 1 and "internal error: ValueError: injected fault" in err


# -- models, show, help -------------------------------------------------------------------------

def test_models(capsys):
    rc, out, err = run(capsys, "models")
    assert rc == 0
    lines = out.strip().splitlines()
    names = [ln.split()[0] for ln in lines]
    assert names == iw.list_models()
    assert "orthoglide" in names and "3rpr" in names
    orth = lines[names.index("orthoglide")]
    assert "3 pose" in orth and "Orthoglide" in orth


def test_show(capsys):
    rc, out, err = run(capsys, "show", "orthoglide")
    assert rc == 0
    assert "det A" in out and "det B" in out
    assert "-8*(-rho1 + x)*(-rho2 + y)*(-rho3 + z)" in out
    assert "rho1 in [0, 4]" in out and "x in [-2, 2]" in out
    rc, out, err = run(capsys, "show", "3rpr", "--json")
    assert rc == 0
    info = json.loads(out)
    assert info["name"] == "3rpr" and info["periodic"] == ["alpha"]
    assert len(info["equations"]) == 3


def test_help(capsys):
    rc, out, err = run(capsys, "--help")
    assert rc == 0 and "map" in out and "models" in out
    rc, out, err = run(capsys, "map", "--help")
    assert rc == 0 and "--slice" in out and "--eps" in out


# -- path ---------------------------------------------------------------------------------------

def test_path_calls_check_trajectory(capsys, monkeypatch):
    calls = []

    def check_trajectory(model, **kw):
        calls.append((model.name, kw))
        return types.SimpleNamespace(singularity_free=False,
                                     singular_times=[(np.float64(0.5), 0.5000001)])
    monkeypatch.setattr(trajectory, "check_trajectory", check_trajectory)
    rc, out, err = run(capsys, "path", "orthoglide", "--pose", "x=8/7*sin(t)^3", "y=0",
                       "z=0", "--t", "-pi", "pi", "--mode", "++-")
    assert rc == 0, err
    assert calls == [("orthoglide", dict(pose={"x": "8/7*sin(t)^3", "y": "0", "z": "0"},
                                         t=("-pi", "pi"), working_mode=(1, 1, -1)))]
    assert "singular (certified)" in out and "singular time in [0.5, " in out
    rc, out, err = run(capsys, "path", "orthoglide", "--joints", "rho1=1+t", "--json")
    assert rc == 0, err
    assert json.loads(out)["singularity_free"] is False
    assert calls[-1][1] == dict(joints={"rho1": "1+t"}, t=("0", "1"))
    rc, out, err = run(capsys, "path", "orthoglide", "--joints", "rho1=t", "--mode", "+x")
    assert_one_line_error(rc, out, err)
