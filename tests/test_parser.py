"""The whitelist expression parser and the rejection of malformed model files."""

import os
from pathlib import Path

import pytest
import sympy

from intervalws.errors import ModelError
from intervalws.model import load_model
from intervalws.parser import MAX_DEPTH, parse_equation, parse_expression

x, y, rho = sympy.symbols("x y rho")
SYMS = {"x": x, "y": y, "rho": rho}
BAD = Path(__file__).parent / "data" / "bad_models"


def p(text):
    return parse_expression(text, SYMS, file="t.toml", field="f")


def bad(text):
    with pytest.raises(ModelError) as info:
        p(text)
    assert info.value.file == "t.toml" and info.value.field == "f"
    assert str(info.value).startswith("t.toml: field 'f': ")
    return info.value.problem


# -- numbers are exact ---------------------------------------------------------------------

@pytest.mark.parametrize("text, value", [
    ("15.91", sympy.Rational(1591, 100)),
    ("1e-3", sympy.Rational(1, 1000)),
    ("2.5E2", sympy.Integer(250)),
    (".5", sympy.Rational(1, 2)),
    ("7", sympy.Integer(7)),
    ("0.1", sympy.Rational(1, 10)),
    ("1/3", sympy.Rational(1, 3)),
])
def test_numbers_are_exact_rationals(text, value):
    result = p(text)
    assert result == value and isinstance(result, sympy.Rational)


def test_constants():
    assert p("pi") == sympy.pi
    assert p("E") == sympy.E
    assert p("sqrt(3)/2") == sympy.sqrt(3) / 2


# -- precedence -------------------------------------------------------------------------

@pytest.mark.parametrize("text, expected", [
    ("-x^2", -(x**2)),
    ("-x**2", -(x**2)),
    ("2^3^2", sympy.Integer(512)),          # right associative: 2^(3^2)
    ("x^-2", x**-2),
    ("2*x^2", 2 * x**2),
    ("x - y - rho", x - y - rho),           # left associative
    ("x / y / rho", x / y / rho),
    ("x + y*rho", x + y * rho),
    ("(x + y)*rho", (x + y) * rho),
    ("-(x - 1)^2", -(x - 1) ** 2),
    ("+x", x),
    ("--x", x),
    ("2*-x", -2 * x),
    ("atan2(y, x)", sympy.atan2(y, x)),
    ("abs(x) + exp(y) + log(rho)", sympy.Abs(x) + sympy.exp(y) + sympy.log(rho)),
    ("sin(x)^2 + cos(x)^2", sympy.sin(x) ** 2 + sympy.cos(x) ** 2),
    ("tan(x)", sympy.tan(x)),
])
def test_precedence(text, expected):
    assert sympy.simplify(p(text) - expected) == 0
    assert p(text) == expected


# -- power rules ------------------------------------------------------------------------

def test_half_integer_powers_are_square_roots():
    assert p("x^(1/2)") == sympy.sqrt(x)
    assert p("x^(3/2)") == sympy.sqrt(x) ** 3
    assert p("x^64") == x**64
    assert p("x^-64") == x**-64


@pytest.mark.parametrize("text", ["x^y", "2^x", "x^65", "x^100000", "10^1000", "x^(10^9)",
                                  "x^(1/3)", "x^pi", "x^0.3", "((2^64)^64)^64"])
def test_forbidden_exponents(text):
    problem = bad(text)
    assert "exponent" in problem or "too large" in problem


# -- equations ----------------------------------------------------------------------------

def test_equation_with_equal_sign():
    e = parse_equation("x^2 + y^2 = rho^2", SYMS)
    assert e == x**2 + y**2 - rho**2
    assert parse_equation("x - 1", SYMS) == x - 1
    with pytest.raises(ModelError, match="second '='"):
        parse_equation("x = y = 1", SYMS)
    with pytest.raises(ModelError, match="'=' at column 3"):
        parse_expression("x = 1", SYMS)
    with pytest.raises(ModelError, match="=="):
        parse_equation("x == 1", SYMS)


# -- errors -------------------------------------------------------------------------------

def test_error_messages_name_token_and_column():
    assert bad("foo + x") == "unknown symbol 'foo' at column 1"
    assert bad("gamma(x)").startswith("unsupported function 'gamma' at column 1")
    assert bad("x + y.__class__") == "unexpected character '.' at column 6"
    assert bad("'abc'") == "unexpected character \"'\" at column 1"
    assert "column 2" in bad("2x")
    assert "expected ')'" in bad("(x + 1")
    assert "division by zero" in bad("1/0")
    assert "division by zero" in bad("0^-1")
    assert "takes 2 arguments" in bad("atan2(x)")
    assert "takes 1 argument" in bad("sin(x, y)")
    assert "needs parentheses" in bad("sin + x")
    assert "empty" in bad("")
    assert "unexpected character" in bad("x # y")
    assert "unexpected character" in bad("x[0]")
    assert "unexpected character 'ρ'" in bad("ρ")
    assert "is a symbol, not a function" in bad("x(y)")


def test_no_code_is_executed(tmp_path):
    target = tmp_path / "pwned"
    problem = bad(f"__import__('os').system('touch {target}')")
    assert "unexpected character" in problem or "unsupported function" in problem
    problem = bad("__import__(os)")
    assert "unsupported function '__import__'" in problem
    assert not target.exists()


def test_limits():
    assert "longer than" in bad("x+" * 6000 + "x")
    deep = "(" * MAX_DEPTH + "x" + ")" * MAX_DEPTH
    assert p(deep) == x
    assert "nested deeper" in bad("(" * (MAX_DEPTH + 1) + "x" + ")" * (MAX_DEPTH + 1))
    assert "nested deeper" in bad("-" * (MAX_DEPTH + 1) + "x")
    assert "too large" in bad("1e100000")


def test_parser_source_has_no_eval():
    source = (Path(__file__).parents[1] / "intervalws" / "parser.py").read_text()
    import re
    for word in ("eval", "exec", "sympify", "parse_expr", "compile", "getattr"):
        assert not re.search(r"(?<![.\w])" + word + r"\(", source), word


# -- malformed model files ---------------------------------------------------------------

BAD_FILES = [
    ("empty.toml", "(file)"),
    ("not_toml.toml", "(file)"),
    ("equation_syntax.toml", "equations[0]"),
    ("unknown_symbol.toml", "equations[0]"),
    ("too_few_equations.toml", "equations"),
    ("missing_bounds.toml", "bounds.z"),
    ("lower_ge_upper.toml", "bounds.x"),
    ("unsupported_function.toml", "equations[0]"),
    ("attribute_access.toml", "equations[0]"),
    ("import_os.toml", "equations[0]"),
    ("huge_exponent.toml", "equations[0]"),
    ("non_numeric_parameter.toml", "parameters.L"),
    ("boolean_parameter.toml", "parameters.L"),
    ("complex_parameter.toml", "parameters.L"),
    ("duplicate_names.toml", "pose[2]"),
    ("unknown_field.toml", "limits"),
    ("infinite_bound.toml", "bounds.x"),
    ("missing_joints.toml", "joints"),
]


def test_every_bad_file_is_tested():
    assert {f for f, _ in BAD_FILES} == {f.name for f in BAD.glob("*.toml")}
    assert len(BAD_FILES) >= 12


@pytest.mark.parametrize("filename, field", BAD_FILES)
def test_bad_model_files(filename, field):
    pwned = Path("/tmp/iw_pwned")
    existed = pwned.exists()
    with pytest.raises(ModelError) as info:
        load_model(BAD / filename)
    err = info.value
    assert filename in str(err) and filename in err.file
    assert f"field '{field}'" in str(err)
    assert err.field == field
    if filename == "import_os.toml" and not existed:
        assert not pwned.exists()


def test_specific_problems():
    def problem(name):
        with pytest.raises(ModelError) as info:
            load_model(BAD / name)
        return info.value.problem
    assert "line 3" in problem("not_toml.toml")            # tomllib's position
    assert "unknown symbol 'foo'" in problem("unknown_symbol.toml")
    assert "unsupported function 'gamma'" in problem("unsupported_function.toml")
    assert "'.'" in problem("attribute_access.toml")
    assert "100000" in problem("huge_exponent.toml")
    assert "duplicate name 'x'" in problem("duplicate_names.toml")
    assert "not below" in problem("lower_ge_upper.toml")
    assert "missing" in problem("missing_bounds.toml")
    assert "not a real number" in problem("complex_parameter.toml")


def test_error_is_value_error_and_picklable():
    import pickle
    err = ModelError("a.toml", "bounds.x", "bad")
    assert isinstance(err, ValueError)
    again = pickle.loads(pickle.dumps(err))
    assert (again.file, again.field, again.problem, str(again)) == \
        ("a.toml", "bounds.x", "bad", "a.toml: field 'bounds.x': bad")
