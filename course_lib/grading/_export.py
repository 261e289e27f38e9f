"""Encode answers as plain data: the code the grader sends into a kernel to read its variables.

Standalone (standard library, plus SymPy/NumPy only if the kernel already imported them): the
grader sends this file's source with each export request, so a notebook that deleted, replaced or
monkeypatched anything of ``course_lib`` still exports with this code. The output is *data*, a
flat table of nodes that the grader parses under a whitelist (:mod:`course_lib.grading.wire`);
the grader never evaluates text that comes out of a kernel.

A kernel can of course lie: a notebook that rewrites this code can publish any table it likes.
That buys nothing a student could not type as an answer, because the verdict is computed from
the table by the grader's own checks.

Node format: ``[tag, fields, children]``, children being indices of earlier nodes (a DAG, so a
shared sub-expression is sent once and an expression tree of exponential size cannot blow up).
"""

MIME = "application/x-course-lib-answers"

_CONSTANTS = ("Pi", "Exp1", "ImaginaryUnit", "Infinity", "NegativeInfinity", "ComplexInfinity",
              "NaN", "EulerGamma", "GoldenRatio", "Catalan")


class _TooBig(Exception):
    pass


def encode(obj, max_nodes=200000, max_elements=100000):
    """``{"nodes": [...], "root": i}`` for ``obj``; raises ``_TooBig`` past the limits."""
    import sys
    sp = sys.modules.get("sympy")
    np = sys.modules.get("numpy")
    nodes, memo = [], {}
    keep = []  # keep every visited object alive so that ids stay unique during the walk

    def name_of(t):
        return getattr(t, "__name__", "")

    def energy(x, attr):
        try:
            value = getattr(x, attr)
        except Exception:  # noqa: BLE001 - an EOM without that energy
            return None
        return value if isinstance(value, sp.Basic) else None

    def describe(x):
        """(tag, fields, children) of one object."""
        t = type(x)
        if x is None:
            return "None", [], []
        if x is Ellipsis:
            return "Ellipsis", [], []
        if t is bool:
            return "bool", [x], []
        if t is int:
            s = str(x) if abs(x) < 10 ** 1000 else None
            return ("int", [s], []) if s else ("Unsupported", ["a huge integer"], [])
        if t is float:
            return "float", [repr(x)], []
        if t is complex:
            return "complex", [repr(x.real), repr(x.imag)], []
        if t is str:
            return "str", [x[:200], len(x)], []
        if t in (list, tuple):
            if len(x) > max_elements:
                raise _TooBig(f"a {t.__name__} of {len(x)} items")
            return t.__name__, [], list(x)
        if t is dict:
            if len(x) > max_elements:
                raise _TooBig(f"a dict of {len(x)} items")
            flat = []
            for k, v in x.items():
                flat += [k, v]
            return "dict", [], flat
        if np is not None:
            if isinstance(x, np.ndarray):
                if x.size > max_elements:
                    raise _TooBig(f"an array of {x.size} items")
                items = x.ravel().tolist() if x.dtype.kind in "biufc" else list(x.ravel())
                return "ndarray", [list(x.shape)], items
            if isinstance(x, np.generic) and x.dtype.kind in "biufc":
                return describe(x.item())
        if sp is not None:
            if name_of(t) == "EOM" and all(hasattr(x, a) for a in ("mass_matrix", "forcing", "q", "u")):
                return "EOM", [], [x.mass_matrix, x.forcing, x.q, x.u, getattr(x, "qdot", x.u),
                                   getattr(x, "inputs", None), energy(x, "kinetic_energy"),
                                   energy(x, "potential_energy")]
            if isinstance(x, sp.MatrixBase):
                if x.rows * x.cols > max_elements:
                    raise _TooBig(f"a {x.rows}x{x.cols} matrix")
                return "Matrix", [x.rows, x.cols], list(x)
            if isinstance(x, sp.Basic):
                return describe_basic(x)
        name = getattr(t, "__qualname__", "object")
        return "Unsupported", [str(name)[:80]], []

    def describe_basic(x):
        from sympy.core.function import AppliedUndef
        name = type(x).__name__
        if isinstance(x, sp.Symbol):
            return "Symbol", [str(x.name)[:200]], []
        if isinstance(x, sp.Integer):
            p = int(x.p)
            if abs(p) >= 10 ** 1000:
                return "Unsupported", ["a huge integer"], []
            return "Integer", [str(p)], []
        if isinstance(x, sp.Rational):
            return "Rational", [str(int(x.p)), str(int(x.q))], []
        if isinstance(x, sp.Float):
            from mpmath.libmp import prec_to_dps, to_str
            prec = int(x._prec)
            return "Float", [to_str(x._mpf_, max(prec_to_dps(prec) + 3, 17)), prec], []
        if name in _CONSTANTS:
            return "Const", [name], []
        if isinstance(x, sp.Derivative):
            counts = [int(c) for _, c in x.variable_count]
            return "Derivative", [counts], [x.expr] + [v for v, _ in x.variable_count]
        if isinstance(x, AppliedUndef):
            return "Undef", [str(name)[:200]], list(x.args)
        if isinstance(x, (sp.Add, sp.Mul, sp.Pow)):
            return name, [], list(x.args)
        if isinstance(x, sp.Equality):
            return "Eq", [], [x.lhs, x.rhs]
        if isinstance(x, sp.Tuple):
            return "Tuple", [], list(x.args)
        if isinstance(x, sp.Function):
            return "Fn", [str(name)[:80]], list(x.args)
        return "Unsupported", [str(name)[:80]], []

    described = {}
    stack = [obj]
    while stack:
        x = stack[-1]
        key = id(x)
        if key in memo:
            stack.pop()
            continue
        if key not in described:
            described[key] = describe(x)
            keep.append(x)
            keep.extend(described[key][2])
            stack.extend(c for c in reversed(described[key][2]) if id(c) not in memo)
            continue
        tag, fields, children = described[key]
        if any(id(c) not in memo for c in children):
            raise _TooBig("a structure that contains itself")
        memo[key] = len(nodes)
        nodes.append([tag, fields, [memo[id(c)] for c in children]])
        stack.pop()
        if len(nodes) > max_nodes:
            raise _TooBig(f"more than {max_nodes} distinct sub-expressions")
    return {"nodes": nodes, "root": memo[id(obj)]}


def export(user_ns, request):
    """The answers named in ``request`` as data; what the grader reads out of a kernel.

    ``request``: ``{"nonce": str, "exprs": {key: python expression}, "names": bool}``. Each
    expression (written by the instructor, e.g. ``"M_hand"``) is evaluated in the notebook's
    namespace; an expression that raises NameError is reported missing.
    """
    out = {"nonce": request["nonce"], "values": {}}
    for key, spec in request["exprs"].items():
        expr, setup = (spec, "") if isinstance(spec, str) else (spec["expr"], spec.get("setup", ""))
        try:
            try:
                value = eval(expr, user_ns)  # noqa: S307 - instructor's text, student's kernel
            except NameError:
                if not setup:
                    raise
                # the instructor's check cell derives the answer (e.g. renames its symbols):
                # redo that on a copy of the namespace, for a notebook whose check cell is gone
                ns = dict(user_ns)
                exec(setup, ns)  # noqa: S102
                value = eval(expr, ns)  # noqa: S307
        except NameError as exc:
            out["values"][key] = {"missing": True, "name": str(getattr(exc, "name", "") or "")[:100]}
            continue
        except Exception as exc:  # noqa: BLE001
            out["values"][key] = {"error": f"{type(exc).__name__}: {exc}"[:300]}
            continue
        try:
            out["values"][key] = {"data": encode(value, request.get("max_nodes", 200000))}
        except _TooBig as exc:
            out["values"][key] = {"error": f"too large to grade: {exc}"}
        except Exception as exc:  # noqa: BLE001
            out["values"][key] = {"error": f"could not be read: {type(exc).__name__}: {exc}"[:300]}
    if request.get("names"):
        out["names"] = sorted(k for k in list(user_ns) if isinstance(k, str)
                              and not k.startswith("_") and k.isidentifier())[:2000]
    return out


def publish(user_ns, request):
    """Run :func:`export` and publish the result as one display message of type :data:`MIME`."""
    import json
    from IPython.display import publish_display_data
    publish_display_data({MIME: json.dumps(export(user_ns, request))})


if "_COURSE_LIB_REQUEST" in globals():  # sent into a kernel by the grader
    publish(globals()["_COURSE_LIB_USER_NS"], globals()["_COURSE_LIB_REQUEST"])
