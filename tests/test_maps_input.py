"""Bad input to ``map_workspace`` / ``map_joint_space`` and ``intervalws map`` (issue 12):
each case is ONE clear :class:`~intervalws.errors.InputError` (a ``ValueError``) that names
the argument, raised before any map runs; on the command line, one line and exit code 2.

Cases: eps <= 0, non-finite or not a number (also per coordinate); a slice outside the
pose box / the joint limits, or non-finite; a box with a non-finite bound, inverted, empty
or leaving the model's range; a model whose search domain D or paved box is not bounded in
floats (a TOML or Python model cannot hold an infinite bound: refused at load time with the
file and field; a bound whose width overflows the float range loads, and the map refuses it
with the coordinate named, :func:`intervalws.regions.check_domain`)."""

import math

import numpy as np
import pytest
import sympy

import intervalws as iw
from intervalws import cli
from intervalws.errors import InputError, ModelError

NAN, INF = float("nan"), math.inf
JS = dict(slice={"rho1": 15})

# (function, kwargs, words the message must hold)
CASES = [
    ("ws", dict(eps=0), ["eps", "positive"]),
    ("ws", dict(eps=-0.5), ["eps", "positive"]),
    ("ws", dict(eps=NAN), ["eps", "finite"]),
    ("ws", dict(eps=INF), ["eps", "finite"]),
    ("ws", dict(eps=-INF), ["eps"]),
    ("ws", dict(eps="abc"), ["eps", "number"]),
    ("ws", dict(eps=None), ["eps", "number"]),
    ("ws", dict(eps=True), ["eps", "number"]),
    ("ws", dict(eps=0, method="legs"), ["eps", "positive"]),
    ("ws", dict(eps=0, method="sheets"), ["eps", "positive"]),
    ("js", dict(eps={"rho2": 0, "rho3": 1}, **JS), ["eps", "positive"]),
    ("js", dict(eps={"rho2": NAN, "rho3": 1}, **JS), ["eps", "finite"]),
    ("js", dict(eps={"rho2": 1}, **JS), ["eps", "rho3"]),
    ("ws", dict(eps=0.5, slice={"z": 9}), ["slice", "z", "outside", "pose box"]),
    ("ws", dict(eps=0.5, slice={"z": 9}, method="sheets"), ["slice", "z", "outside"]),
    ("js", dict(eps=0.5, slice={"rho1": 40}), ["slice", "rho1", "outside", "joint limits"]),
    ("js", dict(eps=0.5, slice={"rho1": -1}), ["slice", "rho1", "outside"]),
    ("js", dict(eps=0.5, slice={"rho1": NAN}), ["slice", "rho1", "finite"]),
    ("js", dict(eps=0.5, slice={"rho1": INF}), ["slice", "rho1", "finite"]),
    ("js", dict(eps=0.5, slice={"rho1": sympy.oo}), ["slice", "rho1", "finite"]),
    ("js", dict(eps=0.5, slice={"rho9": 1}), ["slice", "rho9"]),
    ("js", dict(eps=0.5, box={"rho2": (1, INF)}, **JS), ["box", "rho2", "finite"]),
    ("js", dict(eps=0.5, box={"rho2": (-INF, 3)}, **JS), ["box", "rho2", "finite"]),
    ("js", dict(eps=0.5, box={"rho2": (NAN, 3)}, **JS), ["box", "rho2", "finite"]),
    ("js", dict(eps=0.5, box={"rho2": (5, 2)}, **JS), ["box", "rho2", "lo < hi"]),
    ("js", dict(eps=0.5, box={"rho2": (2, 2)}, **JS), ["box", "rho2", "lo < hi"]),
    ("js", dict(eps=0.5, box={"rho2": (0, 2)}, **JS), ["box", "rho2", "range"]),
    ("js", dict(eps=0.5, box={"rho2": 3}, **JS), ["box", "rho2", "pair"]),
    ("js", dict(eps=0.5, box={"rho1": (1, 2)}, **JS), ["box", "rho1"]),
    ("ws", dict(eps=0.5, box={"x": (1, INF)}), ["box", "x", "finite"]),
    ("ws", dict(eps=0.5, method="grid"), ["method"]),
]


@pytest.mark.parametrize("which, kwargs, words", CASES)
def test_one_clear_input_error(which, kwargs, words):
    fn, model = (iw.map_workspace, "orthoglide") if which == "ws" else \
        (iw.map_joint_space, "3rpr")
    with pytest.raises(InputError) as err:
        fn(model, **kwargs)
    msg = str(err.value)
    assert "\n" not in msg and isinstance(err.value, ValueError)
    for w in words:
        assert w in msg, (w, msg)


MODEL = """name = "{name}"
pose = ["x", "y"]
joints = ["r1", "r2"]
equations = ["x^2 + y^2 - r1^2", "(x - 1)^2 + y^2 - r2^2"]
[bounds]
x = [{xlo}, {xhi}]
y = [-2, 2]
[joint_limits]
r1 = [{rlo}, {rhi}]
r2 = [0.5, 2]
"""


def model_file(tmp_path, name="circles", xlo=-2, xhi=2, rlo=0.5, rhi=2):
    path = tmp_path / f"{name}.toml"
    path.write_text(MODEL.format(name=name, xlo=xlo, xhi=xhi, rlo=rlo, rhi=rhi))
    return str(path)


def test_infinite_bounds_are_refused_when_the_model_loads(tmp_path):
    with pytest.raises(ModelError, match=r"bounds\.x.*not finite"):
        iw.load_model(model_file(tmp_path, xlo="-inf", xhi="inf"))
    with pytest.raises(ModelError, match=r"joint_limits\.r1.*not finite"):
        iw.load_model(model_file(tmp_path, rhi="inf"))
    x, y, r = sympy.symbols("x y r")
    with pytest.raises(ModelError, match=r"bounds\.x"):
        iw.Model.from_sympy(name="c", pose=[x, y], joints=[r], equations=[x**2 + y**2 - r**2],
                            constraints=[y - 1], bounds={"x": [-sympy.oo, 2], "y": [-2, 2]},
                            joint_limits={"r": [0, 2]})


@pytest.mark.parametrize("method", [None, "sheets"])
def test_search_domain_not_bounded_in_floats_is_refused(tmp_path, method):
    # finite bounds whose width overflows: the search domain D (pose box) of the DKP
    m = iw.load_model(model_file(tmp_path, xlo="-1e308", xhi="1e308"))
    kw = {} if method is None else dict(method=method)
    with pytest.raises(InputError, match=r"search domain \(pose box\) of circles is not "
                                         r"bounded in x") as err:
        iw.map_joint_space(m, eps=0.5, **kw)
    assert "compact" in str(err.value)
    # the same domain as the paved box of a workspace map (IKP: D = the joint limits)
    m2 = iw.load_model(model_file(tmp_path, name="wide_limits", rlo="-1e308", rhi="1e308"))
    with pytest.raises(InputError, match=r"search domain \(joint limits\) of wide_limits is "
                                         r"not bounded in r1"):
        iw.map_workspace(m2, eps=0.5, **kw)
    with pytest.raises(InputError, match=r"paved box \(pose box\) of circles is not bounded "
                                         r"in x"):
        iw.map_workspace(m, eps=0.5, **kw)


def test_check_domain_directly():
    from intervalws.regions import check_domain
    with pytest.raises(InputError, match="not bounded in y"):
        check_domain(["x", "y"], [0.0, -1e308], [1.0, 1e308], [0.0, 0.0], "pose box")
    with pytest.raises(InputError, match="not bounded in x"):
        check_domain(["x"], [np.nan], [1.0], [0.0], "pose box")
    check_domain(["a"], [-np.inf], [np.inf], [2 * np.pi], "pose box")   # a whole circle


# -- the command line: one line, exit code 2 -------------------------------------------------

def assert_one_line_error(rc, err, *words):
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("intervalws: error: "), err
    assert "Traceback" not in err
    for w in words:
        assert w in lines[0], (w, err)


@pytest.mark.parametrize("argv, words", [
    (["map", "orthoglide", "--eps", "0"], ["eps"]),
    (["map", "orthoglide", "--eps", "nan"], ["eps"]),
    (["map", "orthoglide", "--eps", "inf"], ["eps"]),
    (["map", "orthoglide", "--eps", "-inf"], ["eps"]),
    (["map", "orthoglide", "--slice", "z=9"], ["z"]),
    (["map", "3rpr", "--space", "joint", "--slice", "rho1=40"], ["rho1", "joint limits"]),
    (["map", "3rpr", "--space", "joint", "--slice", "rho1=nan"], ["rho1"]),
    (["map", "3rpr", "--space", "joint", "--slice", "rho1=15", "--box", "rho2=1:inf"],
     ["rho2"]),
    (["map", "3rpr", "--space", "joint", "--slice", "rho1=15", "--box", "rho2=nan:3"],
     ["rho2"]),
    (["map", "3rpr", "--space", "joint", "--slice", "rho1=15", "--box", "rho2=5:2"],
     ["rho2"]),
    (["map", "3rpr", "--space", "joint", "--slice", "rho1=15", "--box", "rho2=0:2"],
     ["rho2"]),
])
def test_cli_bad_map_input_exits_2(capsys, argv, words):
    rc = cli.main(argv)
    assert_one_line_error(rc, capsys.readouterr().err, *words)


def test_cli_unbounded_model_exits_2(capsys, tmp_path):
    rc = cli.main(["map", model_file(tmp_path, xlo="-inf", xhi="inf"), "--space", "joint"])
    assert_one_line_error(rc, capsys.readouterr().err, "bounds.x")
    rc = cli.main(["map", model_file(tmp_path, xlo="-1e308", xhi="1e308"), "--space",
                   "joint", "--eps", "0.5"])
    assert_one_line_error(rc, capsys.readouterr().err, "not bounded in x", "search domain")
