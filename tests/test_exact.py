"""Rigorous enclosures of exact constants (issue 11, items 1, 2 and 7).

Oracles: exact rationals (``fractions.Fraction``), mpmath at 500 digits, and identities that
make a constant exactly 0. Every enclosure ``[lo, hi]`` must contain the exact value.
"""

import math
from fractions import Fraction

import mpmath
import numpy as np
import pytest
import sympy
from hypothesis import HealthCheck, given, settings, strategies as st

import intervalws as iw
from intervalws.codegen import CodegenError, enclose_constant
from intervalws.exact import ConstantError, enclose, proven_zero, rational_bounds
from intervalws.setinv import INSIDE, OUTSIDE

S = sympy.S
sqrt, log, sin, cos = sympy.sqrt, sympy.log, sympy.sin, sympy.cos
ZEROS = [
    log(6) - log(2) - log(3),
    (1 + sqrt(2))**2 - 2 * sqrt(2) - 3,
    sqrt(3 + 2 * sqrt(2)) - 1 - sqrt(2),
    sin(S(3) / 7)**2 + cos(S(3) / 7)**2 - 1,
]
HUGE = (sympy.Integer(2)**4101 + 1) / sympy.Integer(2)**4100


def _contains(lo, hi, value):
    """Exact comparison of the float bounds with a Fraction or an mpf."""
    if isinstance(value, Fraction):
        return (lo == -math.inf or Fraction(lo) <= value) and \
               (hi == math.inf or value <= Fraction(hi))
    return mpmath.mpf(lo) <= value <= mpmath.mpf(hi)


# -- item 1: constants that equal zero -----------------------------------------------------

@pytest.mark.parametrize("c", ZEROS, ids=str)
def test_zero_constants_enclose_zero(c):
    # main: sympy.N gave a tiny point such as [8.85e-221, 8.85e-221] (fails there)
    lo, hi = enclose_constant(c)
    assert lo <= 0.0 <= hi


@pytest.mark.parametrize("c", ZEROS[:3], ids=str)
def test_zero_constants_proven(c):
    assert proven_zero(c)
    assert enclose_constant(c) == (0.0, 0.0)


@pytest.mark.parametrize("c", ZEROS, ids=str)
def test_pave_set_zero_constant_never_outside(c):
    x = sympy.Symbol("x")
    p = iw.pave_set([c * x], [x], [(1, 2)], [(-math.inf, 0)], eps=0.1)
    assert not (p.status == OUTSIDE).any()


# -- item 2: huge and tiny rationals ---------------------------------------------------------

def test_huge_rational_not_a_point():
    # main: rounded at 4000 bits to exactly [2, 2] (fails there)
    lo, hi = enclose_constant(HUGE)
    assert lo == 2.0 and hi == np.nextafter(2.0, 3.0)


def test_pave_set_huge_rational_not_inside():
    x = sympy.Symbol("x")
    p = iw.pave_set([HUGE * x], [x], [(1, 2)], [(-math.inf, 4)], eps=0.1)
    # c*2 > 4: the box holding x = 2 cannot be inside
    lo, hi = p.boxes("inside")
    assert not ((lo[:, 0] <= 2.0) & (2.0 <= hi[:, 0])).any()


@pytest.mark.parametrize("value,expected", [
    (Fraction(1, 2), (0.5, 0.5)),
    (Fraction(1, 10), (0.09999999999999999, 0.1)),
    (Fraction(-1, 10), (-0.1, -0.09999999999999999)),
    (Fraction(2**1024), (1.7976931348623157e308, math.inf)),
    (-Fraction(2**1024), (-math.inf, -1.7976931348623157e308)),
    (Fraction(2**1024 - 2**971), (1.7976931348623157e308, 1.7976931348623157e308)),
    (Fraction(2**1024 - 2**970), (1.7976931348623157e308, math.inf)),
    (Fraction(1, 2**1074), (5e-324, 5e-324)),
    (Fraction(3, 2**1075), (5e-324, 1e-323)),
    (Fraction(1, 2**1075), (0.0, 5e-324)),
    (Fraction(-1, 10**400), (-5e-324, 0.0)),
    (Fraction(0), (0.0, 0.0)),
])
def test_rational_bounds_edges(value, expected):
    assert rational_bounds(value) == expected


def test_float_is_exact_binary():
    assert enclose(sympy.Float(0.1)) == (0.1, 0.1)
    assert enclose(0.1) == (0.1, 0.1)


# -- errors ------------------------------------------------------------------------------

@pytest.mark.parametrize("c", [sqrt(1 - sqrt(2)), sympy.I + 1, (-2)**S("1/3"),
                               sympy.gamma(S(1) / 3), 1 / (log(6) - log(2) - log(3)),
                               log(log(6) - log(2) - log(3) + 0 * sqrt(2))],
                         ids=str)
def test_bad_constants_raise(c):
    with pytest.raises(CodegenError):
        enclose_constant(c)


def test_constant_error_is_codegen_error():
    assert issubclass(ConstantError, CodegenError)


# -- property tests ----------------------------------------------------------------------

_pos = st.fractions(min_value=Fraction(1, 50), max_value=50, max_denominator=60)
_arg = st.fractions(min_value=-20, max_value=20, max_denominator=60)


def _q(f):
    return sympy.Rational(f.numerator, f.denominator)


def _zero_expr(kind, a, b):
    A, B = _q(a), _q(b)
    Add, Mul, Pow = sympy.Add, sympy.Mul, sympy.Pow
    if kind == "pythagoras":
        return sin(A)**2 + cos(A)**2 - 1
    if kind == "double":
        return sin(2 * A) - 2 * sin(A) * cos(A)
    if kind == "log":
        p = abs(A) + 1
        return Add(log(p * B), -log(p), -log(B), evaluate=False)
    if kind == "exp":
        return Add(Mul(sympy.exp(A), sympy.exp(_q(b)), evaluate=False),
                   -sympy.exp(A + B), evaluate=False)
    if kind == "radicals":
        ra, rb = sqrt(abs(A) + 1), sqrt(B)
        return Add(Pow(Add(ra, rb, evaluate=False), 2, evaluate=False),
                   -(abs(A) + 1), -B, -2 * sqrt((abs(A) + 1) * B), evaluate=False)
    if kind == "nested":
        p, q = abs(A) + 1, B
        return Add(sqrt(p + q + 2 * sqrt(p * q)), -sqrt(p), -sqrt(q), evaluate=False)
    raise AssertionError(kind)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(["pythagoras", "double", "log", "exp", "radicals", "nested"]),
       _arg, _pos)
def test_zero_identities_contain_zero(kind, a, b):
    c = _zero_expr(kind, a, b)
    lo, hi = enclose(c)
    assert lo <= 0.0 <= hi, (c, lo, hi)
    assert hi - lo < 1e-300           # the ball shrank to (nearly) nothing


def _mp(expr):
    mpmath.mp.dps = 500
    try:
        return sympy.lambdify([], expr, modules="mpmath")()
    finally:
        mpmath.mp.dps = 15


@settings(max_examples=60, deadline=None)
@given(st.integers(-(2**5000), 2**5000), st.integers(1, 2**5000), st.integers(-1400, 1400))
def test_huge_and_tiny_rationals(p, q, k):
    v = Fraction(p, q) * Fraction(2)**k
    lo, hi = enclose(sympy.Rational(v.numerator, v.denominator))
    assert _contains(lo, hi, v)
    mpmath.mp.dps = 500
    try:
        assert _contains(lo, hi, mpmath.mpf(v.numerator) / v.denominator)
    finally:
        mpmath.mp.dps = 15
    # tight: the neighbours of lo and hi are on the wrong side
    if lo == hi:
        assert Fraction(lo) == v
    else:
        assert math.isinf(lo) or math.isinf(hi) or np.nextafter(lo, math.inf) == hi


@settings(max_examples=40, deadline=None)
@given(_pos, _pos, st.integers(-400, 400))
def test_irrational_constants_against_mpmath(a, b, k):
    A, B = _q(a), _q(b)
    scale = sympy.Integer(10)**k
    for c in (sqrt(A) + sqrt(B), scale * sympy.pi * sqrt(A), log(A) * sympy.exp(B) / scale,
              sympy.atan(A - B), sin(A * scale) if abs(k) < 50 else cos(A)):
        lo, hi = enclose(c)
        assert _contains(lo, hi, _mp(c)), (c, lo, hi)


# -- item 7: domains that sympy's rewrites would drop --------------------------------------

from intervalws.errors import ModelError  # noqa: E402
from intervalws.model import Model  # noqa: E402
from intervalws.parser import lost_conditions, parse_expression  # noqa: E402

_x, _y, _r = sympy.symbols("x y r")
_SYMS = {"x": _x, "y": _y, "r": _r}


@pytest.mark.parametrize("text", ["sqrt(x)^2", "sqrt(x)*sqrt(x)", "x/x", "(x + 1)/(x + 1)",
                                  "exp(log(x))", "x^(-1/2)*x", "0*log(x)", "(x^(1/2))^2",
                                  "x/sqrt(x)"])
def test_lost_domain_refused(text):
    # main: "sqrt(x)^2" parsed to x, defined on all of R (fails there)
    with pytest.raises(ModelError, match=r"no longer shows that condition"):
        parse_expression(text, _SYMS, file="f.toml", field="equations[0]")


@pytest.mark.parametrize("text,expected", [
    ("sqrt(4*x)", 2 * sqrt(_x)), ("1/(2*x*y)", 1 / (2 * _x * _y)), ("x/x^2", 1 / _x),
    ("2*log(x)", 2 * log(_x)), ("sqrt(x^2)", sqrt(_x**2)), ("x^(3/2)", _x**S("3/2")),
    ("sqrt(-x)", sqrt(-_x)),
])
def test_visible_domain_kept(text, expected):
    assert parse_expression(text, _SYMS) == expected


def test_pave_set_of_parsed_sqrt_square():
    # main: sqrt(x)^2 <= 0 on [-2, -1] was INSIDE although sqrt(x) is undefined there
    with pytest.raises(ModelError):
        e = parse_expression("sqrt(x)^2", _SYMS)
        p = iw.pave_set([e], [_x], [(-2, -1)], [(-math.inf, 0)], eps=0.1)
        assert not (p.status == INSIDE).any()


def test_constant_domains_proven():
    with pytest.raises(ModelError, match="not a real number"):
        parse_expression("sqrt(1 - 4)^2", {})
    with pytest.raises(ModelError, match="division by zero"):
        parse_expression("1/(log(6) - log(2) - log(3))", {})
    assert parse_expression("sqrt(log(6) - log(2) - log(3))^2", {}) == log(6) - log(2) - log(3)


def _model(eq, **extra):
    return Model(dict(name="c", pose=["x", "y"], joints=["r"], equations=[eq],
                      constraints=["y - 1"], bounds={"x": [-2, 2], "y": [-2, 2]},
                      joint_limits={"r": [0, 2]}, **extra))


@pytest.mark.parametrize("eq", ["sqrt(x)^2 + y^2 - r^2", "x*(r - 1)/(r - 1) - y + r",
                                "exp(log(x + 2)) - r", "sqrt(L - x)^2 - r"])
def test_model_refuses_lost_domain(eq):
    with pytest.raises(ModelError) as err:
        _model(eq, parameters={"L": 1})
    assert err.value.field == "equations[0]" and "no longer shows" in err.value.problem


@pytest.mark.parametrize("eq", ["sqrt(x + 2)*sqrt(x + 2) - r", "x*(r + 1)/(r + 1) - y + r",
                                "exp(log(x + 3)) - r", "sqrt(L - x)^2 - r"])
def test_model_accepts_domain_proven_on_box(eq):
    # the folded condition holds on the whole pose box and joint limits
    m = _model(eq, parameters={"L": 2})
    assert not lost_conditions(m.equations[0], []) and m.equations


def test_model_parameter_domains():
    with pytest.raises(ModelError, match="parameters.P"):
        _model("x^2 + y^2 - r^2", parameters={"P": "sqrt(1 - 4)^2"})
    with pytest.raises(ModelError, match="parameters.P"):
        _model("x^2 + y^2 - r^2", parameters={"P": "1/(log(6) - log(2) - log(3))"})
    m = _model("x^2 + y^2 - r^2", parameters={"P": "log(6) - log(2) - log(3)"})
    assert enclose(m.parameters["P"]) == (0.0, 0.0)


# -- audit: bounds given by the user ------------------------------------------------------

def test_pave_set_target_bound_must_be_a_double():
    # main: y = 1/3 became the nearest double 0.333...33 (above 1/3 when rounded up)
    x = sympy.Symbol("x")
    with pytest.raises(ValueError, match="not a double"):
        iw.pave_set([x], [x], [(0, 1)], [(-math.inf, S(1) / 3)], eps=0.1)
    p = iw.pave_set([x], [x], [(0, S(1) / 3)], [(-sympy.oo, S(1) / 2)], eps=0.1)
    assert Fraction(p.upper.max()) >= Fraction(1, 3)      # box rounded outward


def test_trajectory_time_bounds_exact():
    from intervalws.continuation import parse_time as _parse_time
    e, (lo, hi) = _parse_time(2**60 + 1, "t[0]")
    assert Fraction(lo) <= 2**60 + 1 <= Fraction(hi) and lo < hi
    e, (lo, hi) = _parse_time("log(6) - log(2) - log(3)", "t[0]")
    assert lo <= 0 <= hi


def test_float_bounds_of_zero_constant():
    from intervalws.exact import float_bounds as _float_bounds
    z = log(6) - log(2) - log(3)
    lo, hi = _float_bounds([(z, z + 1)])
    assert lo[0] <= 0 <= hi[0]


# -- one function table: exact.py's rules are read from functions.FUNCTIONS -----------------

def test_every_function_of_the_table_is_enclosed_exactly():
    """Each function a constant may use (functions.PARAMETER_FUNCTIONS) has an Arb rule: its
    value at 2/7 (atan2 at (2/7, -1), a second-quadrant angle) is enclosed and holds
    mpmath's 50-digit value; each function with an interval kernel (functions.PRINTED) has a
    rule in sign_on_box: on [1/4, 1/2] the sign proven is the true one."""
    from intervalws.exact import sign_on_box
    from intervalws.functions import FUNCTIONS, PARAMETER_FUNCTIONS, PRINTED
    with mpmath.workdps(50):
        a = sympy.Rational(2, 7)
        for name, (fn, arity) in PARAMETER_FUNCTIONS.items():
            e = fn(a) if arity == 1 else fn(a, -1)
            g = mpmath.fabs if name == "abs" else getattr(mpmath, name)
            ref = g(*([mpmath.mpf(2) / 7] + [mpmath.mpf(-1)] * (arity - 1)))
            lo, hi = enclose(e)
            tight = hi - lo <= 1e-15 * max(1.0, abs(float(ref)))
            assert _contains(lo, hi, ref) and tight, name
        x = sympy.Symbol("x")
        for f in PRINTED.values():
            e = f.sympy(x) - f.sympy(sympy.Rational(1, 8))     # its sign on the box
            g = mpmath.fabs if f.name == "abs" else getattr(mpmath, f.name)
            ref = [g(v) - g(mpmath.mpf(1) / 8) for v in (mpmath.mpf(1) / 4, mpmath.mpf(1) / 2)]
            got = sign_on_box(e, {x: (sympy.Rational(1, 4), sympy.Rational(1, 2))})
            assert got, f.name                                  # a rule ran, a sign proved
            if "> 0" in got:
                assert all(r > 0 for r in ref), f.name
            if "!= 0" in got and "> 0" not in got:
                assert all(r < 0 for r in ref), f.name
        assert set(FUNCTIONS) >= set(PARAMETER_FUNCTIONS)
