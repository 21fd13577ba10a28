"""Rigorous float enclosures of exact constants (rationals, radicals, pi, logs, ...).

Every bound that the library derives from an exact value (a model parameter, a bound, a
joint limit, a slice value, a time bound, a constant in a generated kernel) goes through
this module. Nothing here uses ``sympy.N``, ``evalf`` or ``float()`` of an inexact value as
a bound:

- **Rationals** (and sympy ``Float``s, whose value is an exact binary fraction) are rounded to
  the nearest doubles below and above by integer arithmetic (:func:`rational_bounds`):
  exactly representable values stay point intervals, values beyond the double range go to
  ``(max_float, inf)`` (or ``(-inf, -max_float)``), tiny ones to ``(0, 5e-324)``.
- **Other constants** are evaluated as FLINT ``arb`` balls (python-flint), node by node over
  the sympy tree, at a working precision raised from :data:`START_PREC` to :data:`MAX_PREC`
  bits until the ball is accurate to about 62 bits (it then excludes 0) or is exact. The
  ball's endpoints are dyadic numbers and are rounded outward to doubles exactly.
- A ball that still contains 0 at :data:`MAX_PREC` keeps an enclosure that contains 0, unless
  the constant is **proven** to be exactly 0, which gives ``(0.0, 0.0)``:

  * an algebraic constant (rationals, ``+``, ``*``, rational powers) by an annihilating
    polynomial built with exact resultants, whose irreducible factors other than ``x`` are
    each shown non-zero on the ball (so the constant is a root of ``x``);
  * otherwise by sympy rewrites that are identities (``expand_log`` with integer
    factoring, ``expand``, ``trigsimp``, ``simplify``) giving the structural ``0``.

Domains are checked, not assumed: a square root or an even root needs a base proven
``>= 0`` (a proven exact 0 is accepted), a fractional or irrational power of a negative base
is complex and raises, ``log`` needs an argument proven ``> 0``, a division a denominator
proven ``!= 0``. Unsupported nodes and complex constants raise :class:`ConstantError` (a
:class:`~intervalws.errors.CodegenError`) naming the expression.

>>> import sympy
>>> enclose(sympy.log(6) - sympy.log(2) - sympy.log(3))
(0.0, 0.0)
>>> lo, hi = enclose((sympy.Integer(2)**4101 + 1) / sympy.Integer(2)**4100)
>>> lo == 2.0 and hi > 2.0
True
>>> enclose(sympy.Rational(1, 2))
(0.5, 0.5)
"""

from __future__ import annotations

import functools
import math
from fractions import Fraction

import sympy
from flint import arb, ctx, fmpq, fmpz

from .errors import CodegenError
from .functions import FUNCTIONS, PRINTED

__all__ = ["ConstantError", "enclose", "rational_bounds", "float_down", "float_up",
           "exact_value", "proven_zero", "sign_on_box", "as_double", "START_PREC", "MAX_PREC",
           "float_bounds"]

#: First working precision of the arb evaluation (bits).
START_PREC = 128
#: Last working precision: a ball still holding 0 here keeps an enclosure holding 0.
MAX_PREC = 8192
#: Relative accuracy (bits) at which an arb ball is accepted (a double has 53).
_GOAL_BITS = 62
#: Largest degree of an annihilating polynomial tried in the algebraic zero proof.
_MAX_DEGREE = 64
#: Largest expression (sympy count_ops) handed to the rewrite-based zero proof.
_MAX_SIMPLIFY_OPS = 300

_MAX_FLOAT = 1.7976931348623157e308
_NAN = ((0, 0, -123, -1),)          # mpmath's NaN (mpmath.libmp.fnan)
_TINY = 5e-324


class ConstantError(CodegenError):
    """A constant cannot be enclosed soundly: unsupported node, complex value, or a domain
    condition (sqrt base >= 0, log argument > 0, denominator != 0) that cannot be proven."""


class _Imprecise(Exception):
    """The ball is too wide at this precision to decide a domain condition."""


# --------------------------------------------------------------------------------------
# exact rationals -> doubles
# --------------------------------------------------------------------------------------

def _positive_bounds(p, q):
    """Nearest doubles ``(down, up)`` around ``p/q`` with ``p, q > 0`` (Python ints)."""
    e = p.bit_length() - q.bit_length()          # 2^(e-1) < p/q < 2^(e+1)
    if (p << max(0, -e)) < (q << max(0, e)):      # p/q < 2^e
        e -= 1
    # now 2^e <= p/q < 2^(e+1)
    if e > 1023:
        return _MAX_FLOAT, math.inf
    shift = 52 - e if e >= -1022 else 1074        # mantissa of 53 bits, or subnormal grid
    if shift >= 0:
        m, r = divmod(p << shift, q)
    else:
        m, r = divmod(p, q << -shift)
    down = math.ldexp(m, -shift)                  # exact: m < 2^53 on a representable grid
    if r == 0:
        return down, down
    try:
        up = math.ldexp(m + 1, -shift)
    except OverflowError:
        up = math.inf
    return down, up


def rational_bounds(value):
    """``(lo, hi)``: the nearest doubles below and above an exact rational.

    ``value`` is an int, a :class:`fractions.Fraction`, a float (exact already), or a sympy
    Rational / Float. Exactly representable values give ``lo == hi``.

    >>> rational_bounds(Fraction(1, 10))
    (0.09999999999999999, 0.1)
    >>> rational_bounds(-(2**1025))
    (-inf, -1.7976931348623157e+308)
    >>> rational_bounds(Fraction(1, 2**1100))
    (0.0, 5e-324)
    """
    frac = exact_value(value)
    if frac is None:
        raise ConstantError(f"{value!r} is not an exact rational")
    p, q = frac.numerator, frac.denominator
    if p == 0:
        return 0.0, 0.0
    if p > 0:
        return _positive_bounds(p, q)
    down, up = _positive_bounds(-p, q)
    return -up, -down


def exact_value(value):
    """The exact :class:`fractions.Fraction` of an int, float, Fraction, sympy Rational or
    sympy Float; None for anything else (an irrational or symbolic value)."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return Fraction(value)
    if isinstance(value, Fraction):
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ConstantError(f"{value} is not finite")
        return Fraction(value)                    # exact binary value
    if isinstance(value, sympy.Rational):
        return Fraction(int(value.p), int(value.q))
    if isinstance(value, sympy.Float):
        sign, man, exp, bc = value._mpf_
        if man == 0:
            if value._mpf_ != (0, 0, 0, 0):
                raise ConstantError(f"{value} is not finite")
            return Fraction(0)
        if exp > 1 << 20 or exp < -(1 << 20):
            # far outside the double range: a power of two of the right side stands in
            exp = (1 << 20) if exp > 0 else -(1 << 20)
            man = 1
        v = Fraction(man) * (Fraction(2) ** exp)
        return -v if sign else v
    return None


# --------------------------------------------------------------------------------------
# arb evaluation of a sympy constant
# --------------------------------------------------------------------------------------

def _arb_of_float(value):
    sign, man, exp, _ = value._mpf_
    if man == 0:
        if value._mpf_ != (0, 0, 0, 0):
            raise ConstantError(f"constant {value} is not finite")
        return arb(0)
    a = arb((int(man), int(exp)))                 # exact
    return -a if sign else a


def _need(ball, cond, what, expr, final):
    """Raise _Imprecise (or, at the last precision, ConstantError) unless cond holds."""
    if cond:
        return
    if final:
        raise ConstantError(f"cannot prove that {what} in the constant {expr} "
                            f"(enclosure {ball})")
    raise _Imprecise


def _to_arb(e, final, env=None):
    """The arb ball of a constant sympy expression at the current ``ctx.prec`` (``env``:
    symbol -> arb ball, for a range over a box)."""
    if e.is_Integer:
        return arb(fmpz(int(e)))
    if e.is_Rational:
        return arb(fmpq(int(e.p), int(e.q)))
    if e.is_Float:
        return _arb_of_float(e)
    if e is sympy.pi:
        return arb.pi()
    if e is sympy.E:
        return arb.const_e()
    if e.is_Symbol:
        if env is not None and e in env:
            return env[e]
        raise ConstantError(f"{e} is a symbol, not a constant")
    if e is sympy.I:
        raise ConstantError("the imaginary unit I: constants must be real")
    if isinstance(e, sympy.Add):
        acc = arb(0)
        for a in e.args:
            acc += _to_arb(a, final, env)
        return acc
    if isinstance(e, sympy.Mul):
        acc = arb(1)
        for a in e.args:
            acc *= _to_arb(a, final, env)
        return acc
    if isinstance(e, sympy.Pow):
        return _pow(e, final, env)
    f = e.func
    if f in _UNARY:
        if len(e.args) != 1:
            raise ConstantError(f"{f.__name__} takes one argument: {e}")
        a = _to_arb(e.args[0], final, env)
        if f is sympy.log:
            if final and env is None and a.contains(0) and proven_zero(e.args[0]):
                raise ConstantError(f"log of zero in the constant {e}")
            _need(a, a > 0, f"the argument of log is > 0", e, final)
        elif f in (sympy.asin, sympy.acos):
            _need(a, (a >= -1) and (a <= 1), f"the argument of {f.__name__} is in [-1, 1]",
                  e, final)
        r = _UNARY[f](a)
        _need(r, r.is_finite(), "the value is finite", e, final)
        return r
    if f is sympy.atan2:
        y, x = (_to_arb(a, final, env) for a in e.args)
        # the cut: x <= 0 with y = 0; atan2(0, 0) is undefined
        _need(y, (y > 0) or (y < 0) or (x > 0), "atan2 stays off its branch cut", e, final)
        return arb.atan2(y, x)
    if f in (sympy.Min, sympy.Max):
        vals = [_to_arb(a, final, env) for a in e.args]
        acc = vals[0]
        for v in vals[1:]:
            acc = acc.min(v) if f is sympy.Min else acc.max(v)
        return acc
    name = getattr(f, "__name__", type(e).__name__)
    raise ConstantError(f"unsupported function or object '{name}' in the constant {e}")


def _rule(context, name):
    """The function ``name`` of :data:`intervalws.functions.FUNCTIONS` in the ball or
    interval ``context`` (``arb``, mpmath's ``iv``): its method of that name, Python's
    ``abs`` for abs."""
    return abs if name == "abs" else getattr(context, name)


#: The Arb rule of every one-argument function of the table that is a sympy class (sqrt is
#: a power, atan2 takes two arguments: both have rules of their own).
_UNARY = {f.sympy: _rule(arb, n) for n, f in FUNCTIONS.items()
          if f.arity == 1 and isinstance(f.sympy, type)}


def _pow(e, final, env=None):
    base, ex = e.base, e.exp
    if base is sympy.E:
        r = _to_arb(ex, final, env).exp()
        _need(r, r.is_finite(), "the value is finite", e, final)
        return r
    b = _to_arb(base, final, env)
    if ex.is_Integer:
        n = int(ex)
        if n < 0:
            if final and env is None and b.contains(0) and proven_zero(base):
                raise ConstantError(f"division by zero in the constant {e}")
            _need(b, not b.contains(0), "the denominator is != 0", e, final)
            return arb(1) / b ** (-n)
        return b ** n
    if not ex.free_symbols and ex.is_Rational:
        p, q = int(ex.p), int(ex.q)
        if b < 0:
            raise ConstantError(f"constant {e} is complex (a fractional power of a "
                                f"negative base)")
        if not (b > 0):
            if final and env is None and proven_zero(base):
                if p > 0:
                    return arb(0)
                raise ConstantError(f"division by zero in the constant {e}")
            _need(b, False, f"the base {base} is >= 0", e, final)
        r = b.root(q) ** p if p > 0 else arb(1) / b.root(q) ** (-p)
        _need(r, r.is_finite(), "the value is finite", e, final)
        return r
    # a real constant exponent: b**x = exp(x log b), b > 0
    x = _to_arb(ex, final, env)
    if b < 0:
        raise ConstantError(f"constant {e} is complex (an irrational power of a negative "
                            f"base)")
    _need(b, b > 0, f"the base {base} is > 0", e, final)
    r = (x * b.log()).exp()
    _need(r, r.is_finite(), "the value is finite", e, final)
    return r


def _ball(expr, prec, final=False):
    old = ctx.prec
    ctx.prec = prec
    try:
        return _to_arb(expr, final)
    finally:
        ctx.prec = old


def _ball_bounds(ball):
    """Outward doubles of an arb ball (its endpoints are dyadic: rounded exactly)."""
    old = ctx.prec
    ctx.prec = max(old, 64)
    try:
        lo_m, lo_e = ball.lower().man_exp()
        hi_m, hi_e = ball.upper().man_exp()
    finally:
        ctx.prec = old
    return (_dyadic_bounds(int(lo_m), int(lo_e))[0], _dyadic_bounds(int(hi_m), int(hi_e))[1])


def _dyadic_bounds(m, e):
    if m == 0:
        return 0.0, 0.0
    top = abs(m).bit_length() + e
    if top > 1100:                                # beyond the double range
        return (_MAX_FLOAT, math.inf) if m > 0 else (-math.inf, -_MAX_FLOAT)
    if top < -1100:
        return (0.0, _TINY) if m > 0 else (-_TINY, 0.0)
    return rational_bounds(Fraction(m) * Fraction(2) ** e)


# --------------------------------------------------------------------------------------
# exact zero proofs
# --------------------------------------------------------------------------------------

def _is_algebraic(expr):
    for node in sympy.preorder_traversal(expr):
        if node.is_Rational or isinstance(node, (sympy.Add, sympy.Mul)):
            continue
        if isinstance(node, sympy.Pow) and node.exp.is_Rational:
            continue
        return False
    return True


_X = sympy.Dummy("x")
_Y = sympy.Dummy("y")


def _annihilator(e):
    """A non-zero polynomial in _X over QQ with ``e`` among its roots (exact resultants);
    None when its degree would exceed _MAX_DEGREE."""
    x, y = _X, _Y
    if e.is_Rational:
        return sympy.Poly(e.q * x - e.p, x)
    if isinstance(e, (sympy.Add, sympy.Mul)):
        acc = _annihilator(e.args[0])
        for a in e.args[1:]:
            if acc is None:
                return None
            pb = _annihilator(a)
            if pb is None or acc.degree() * pb.degree() > _MAX_DEGREE:
                return None
            if isinstance(e, sympy.Add):      # roots alpha + beta
                f = acc.as_expr().subs(x, x - y)
            else:                             # roots alpha * beta
                f = sympy.expand(y ** acc.degree() * acc.as_expr().subs(x, x / y))
            r = sympy.resultant(sympy.Poly(f, y, x), sympy.Poly(pb.as_expr().subs(x, y), y, x),
                                y)
            acc = sympy.Poly(r, x)
            if acc.is_zero:
                return None
        return acc
    if isinstance(e, sympy.Pow) and e.exp.is_Rational:
        pa = _annihilator(e.base)
        if pa is None:
            return None
        p, q = int(e.exp.p), int(e.exp.q)
        if p < 0:                             # the reciprocal: reversed coefficients
            coeffs = pa.all_coeffs()[::-1]
            while coeffs and coeffs[0] == 0:
                coeffs.pop(0)
            pa = sympy.Poly(coeffs, x)
            p = -p
        if pa.degree() * max(p, q) > _MAX_DEGREE:
            return None
        # beta = alpha^(p/q): beta^q = alpha^p
        r = sympy.resultant(sympy.Poly(x ** q - y ** p, y, x),
                            sympy.Poly(pa.as_expr().subs(x, y), y, x), y)
        out = sympy.Poly(r, x)
        return None if out.is_zero else out
    return None


def _poly_ball(coeffs, ball):
    acc = arb(0)
    for c in coeffs:
        acc = acc * ball + arb(fmpq(int(c.p), int(c.q)))
    return acc


def _algebraic_zero(expr):
    try:
        poly = _annihilator(expr)
    except (sympy.PolynomialError, ValueError, TypeError):
        return False
    if poly is None:
        return False
    _, factors = sympy.factor_list(poly.as_expr(), _X)
    has_x = False
    old = ctx.prec
    ctx.prec = MAX_PREC
    try:
        ball = _to_arb(expr, True)
        for f, _ in factors:
            fp = sympy.Poly(f, _X)
            if fp.degree() == 1 and fp.eval(0) == 0:
                has_x = True
                continue
            if _poly_ball(fp.all_coeffs(), ball).contains(0):
                return False              # another root may lie in the ball
    except ConstantError:
        return False
    finally:
        ctx.prec = old
    return has_x


def _rewrite_zero(expr):
    if sympy.count_ops(expr) > _MAX_SIMPLIFY_OPS:
        return False
    rewrites = (
        lambda e: sympy.expand_log(e, factor=True),
        lambda e: sympy.expand(sympy.expand_log(e, factor=True), trig=True),
        sympy.trigsimp,
        lambda e: sympy.simplify(sympy.expand_log(e, factor=True)),
    )
    for rw in rewrites:
        try:
            if rw(expr) is sympy.S.Zero:
                return True
        except Exception:  # noqa: BLE001 - a failing rewrite proves nothing
            continue
    return False


@functools.lru_cache(maxsize=4096)
def proven_zero(expr):
    """True only when the constant ``expr`` is proven to be exactly 0 (see the module
    docstring); False means "not proven", not "non-zero"."""
    expr = sympy.sympify(expr)
    if expr is sympy.S.Zero:
        return True
    if _is_algebraic(expr):
        return _algebraic_zero(expr)
    return _rewrite_zero(expr)


# --------------------------------------------------------------------------------------
# public entry points
# --------------------------------------------------------------------------------------

def enclose(expr):
    """``(lo, hi)`` doubles with ``lo <= expr <= hi`` for a real constant expression.

    ``expr``: a sympy expression without free symbols (or an int, float, Fraction, or a
    string sympy parses). Raises :class:`ConstantError` for an unsupported node, a complex
    value or a domain condition that cannot be proven.

    >>> import sympy
    >>> lo, hi = enclose(sympy.sqrt(2))
    >>> lo < hi and lo * lo < 2 < hi * hi
    True
    >>> enclose((1 + sympy.sqrt(2))**2 - 2*sympy.sqrt(2) - 3)
    (0.0, 0.0)
    """
    frac = exact_value(expr)
    if frac is not None:
        return rational_bounds(frac)
    try:
        expr = sympy.sympify(expr)
    except (sympy.SympifyError, TypeError) as err:
        raise ConstantError(f"{expr!r} is not a constant expression: {err}") from None
    return _enclose_expr(expr)


@functools.lru_cache(maxsize=8192)
def _enclose_expr(expr):
    frac = exact_value(expr)
    if frac is not None:
        return rational_bounds(frac)
    if not isinstance(expr, sympy.Expr):
        raise ConstantError(f"{expr!r} is not a real constant expression")
    if expr.free_symbols:
        raise ConstantError(f"{expr} is not a constant: it depends on "
                            + ", ".join(sorted(s.name for s in expr.free_symbols)))
    if expr.has(sympy.zoo, sympy.nan, sympy.oo, -sympy.oo):
        raise ConstantError(f"constant {expr} is not finite")
    prec = START_PREC
    ball = None
    while True:
        try:
            ball = _ball(expr, prec)
        except _Imprecise:
            ball = None
        if ball is not None and ball.is_finite() and (
                ball.is_exact() or ball.rel_accuracy_bits() >= _GOAL_BITS):
            return _ball_bounds(ball)
        if prec >= MAX_PREC:
            break
        prec *= 2
    if ball is None or not ball.is_finite():
        ball = _ball(expr, MAX_PREC, final=True)    # raises the precise domain error
        if not ball.is_finite():
            raise ConstantError(f"cannot enclose the constant {expr} (value not finite "
                                f"at {MAX_PREC} bits)")
    if ball.contains(0) and proven_zero(expr):
        return 0.0, 0.0
    return _ball_bounds(ball)


def sign_on_box(expr, box):
    """Signs that ``expr`` is proven to have on the whole box ``{symbol: (lo, hi)}`` (exact
    bounds): a subset of ``{">= 0", "> 0", "!= 0"}`` (empty when nothing is proven).

    Interval evaluation with mpmath's ``iv`` context (exact endpoints, outward rounding);
    the box bounds and the constants are enclosed by :func:`enclose`. A root or log whose
    argument may leave its domain on the box proves nothing.

    >>> x = sympy.Symbol("x")
    >>> sorted(sign_on_box(x + 2, {x: (-2, 2)}))
    ['>= 0']
    """
    from mpmath import iv
    from mpmath.libmp import mpf_sign

    expr = sympy.sympify(expr)
    iv_rules = {c: _rule(iv, f.name) for c, f in PRINTED.items()}
    env = {}
    for sym, (a, b) in box.items():
        lo, hi = enclose(a)[0], enclose(b)[1]
        env[sym] = iv.mpf([lo, hi])

    def ev(e):
        if e.is_Symbol:
            return env[e]
        if not e.free_symbols:
            lo, hi = enclose(e)
            return iv.mpf([lo, hi])
        if isinstance(e, sympy.Add):
            acc = ev(e.args[0])
            for a in e.args[1:]:
                acc = acc + ev(a)
            return acc
        if isinstance(e, sympy.Mul):
            acc = ev(e.args[0])
            for a in e.args[1:]:
                acc = acc * ev(a)
            return acc
        if isinstance(e, sympy.Pow) and e.exp.is_Integer:
            return ev(e.base) ** int(e.exp)
        if isinstance(e, sympy.Pow) and e.exp.is_Rational and e.exp.q == 2:
            r = iv.sqrt(ev(e.base))
            return r ** int(e.exp.p)
        # the functions with an interval rule in kernels (functions.PRINTED)
        fn = iv_rules.get(e.func)
        if fn is None or len(e.args) != 1:
            raise ConstantError(f"no interval rule for {e}")
        return fn(ev(e.args[0]))

    try:
        r = ev(expr)
    except (ConstantError, ValueError, ZeroDivisionError, KeyError):
        return set()
    a, b = r._mpi_
    sa, sb = mpf_sign(a), mpf_sign(b)
    if a in _NAN or b in _NAN:
        return set()
    out = set()
    if sa >= 0:
        out.add(">= 0")
    if sa > 0:
        out |= {"> 0", "!= 0"}
    if sb < 0:
        out.add("!= 0")
    return out


def as_double(value, what, side=None):
    """A bound given by a user as a double, without a silent rounding.

    Floats (infinities included) are exact already. Any other exact value (int, Fraction,
    sympy number or constant expression, ``sympy.oo``) is enclosed with :func:`enclose`: a
    value that is a double is returned as it is; otherwise ``side=-1`` gives the double below,
    ``side=+1`` the double above (outward rounding of a box), and ``side=None`` refuses it
    (ValueError naming ``what``): a target bound rounded either way could make a
    certificate false.

    >>> as_double(sympy.Rational(1, 4), "y[0] hi")
    0.25
    >>> as_double(sympy.Rational(1, 3), "box[0] lo", side=-1)
    0.3333333333333333
    """
    if isinstance(value, float):
        return float(value)
    if value in (sympy.oo, -sympy.oo):
        return math.inf if value == sympy.oo else -math.inf
    lo, hi = enclose(value)
    if lo == hi:
        return lo
    if side is None:
        raise ValueError(f"{what} = {value} is not a double (it lies strictly between "
                         f"{lo!r} and {hi!r}); pass a float so that the bound is exact")
    return lo if side < 0 else hi


def float_down(value):
    """The largest double ``<= value`` (an exact constant)."""
    return enclose(value)[0]


def float_up(value):
    """The smallest double ``>= value`` (an exact constant)."""
    return enclose(value)[1]


def float_bounds(pairs):
    """Float arrays ``(lo, hi)`` enclosing the exact intervals ``pairs`` [(a, b), ...]: the
    nearest doubles below ``a`` and above ``b`` (:func:`float_down`, :func:`float_up`),
    then one more ulp outward (a margin for a search domain).

    >>> lo, hi = float_bounds([(0, 1)])
    >>> bool(lo[0] < 0 and hi[0] > 1)
    True
    """
    import numpy as np
    lo = np.array([float_down(a) for a, _ in pairs], dtype=float)
    hi = np.array([float_up(b) for _, b in pairs], dtype=float)
    return np.nextafter(lo, -np.inf), np.nextafter(hi, np.inf)
