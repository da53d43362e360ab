"""
The safe parser of the Python-literal strings that Zoo-format files contain (``policy_kwargs``, ``normalize``...).

The RL Zoo evaluates such strings with Python's ``eval``. :func:`safe_eval` never does: it parses the string with
:func:`ast.parse` and walks the tree node by node, accepting literals (numbers, strings, booleans, ``None``, lists,
tuples, dicts), ``dict(key=value, ...)`` and a fixed list of names (:data:`SAFE_NAMES`: activation functions,
optimisers, replay buffers, features extractors, schedules). Anything else (calls, attribute access outside that
list, lambdas, operators, comprehensions, subscripts) is rejected, and nothing is executed.
"""

import ast
import difflib
from collections.abc import Mapping
from typing import Any

from sb3_ddpg_ext.literals.safe_names import names_help, safe_tables

__all__ = ["MAX_EXPRESSION_CHARS", "MAX_EXPRESSION_DEPTH", "safe_eval"]

MAX_EXPRESSION_CHARS = 10_000
MAX_EXPRESSION_DEPTH = 32

_NODE_NAMES = {
    ast.Lambda: "lambda expressions are not allowed",
    ast.BinOp: "operators are not allowed",
    ast.BoolOp: "boolean operators are not allowed",
    ast.Compare: "comparisons are not allowed",
    ast.Subscript: "subscripts are not allowed",
    ast.IfExp: "conditional expressions are not allowed",
    ast.ListComp: "comprehensions are not allowed",
    ast.SetComp: "comprehensions are not allowed",
    ast.DictComp: "comprehensions are not allowed",
    ast.GeneratorExp: "generator expressions are not allowed",
    ast.JoinedStr: "f-strings are not allowed",
    ast.NamedExpr: "assignment expressions are not allowed",
    ast.Starred: "star unpacking is not allowed",
    ast.Await: "await is not allowed",
    ast.Yield: "yield is not allowed",
    ast.YieldFrom: "yield is not allowed",
    ast.Set: "sets are not allowed",
}


def _dotted_name(node: ast.expr) -> str | None:
    """``a.b.c`` for a chain of attribute accesses on a name, else None."""
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if not isinstance(node, ast.Name):
        return None
    parts.append(node.id)
    return ".".join(reversed(parts))


def suggest(name: str, choices: "list[str] | Mapping[str, Any]") -> str:
    """:return: ``" (did you mean 'x'?)"`` for the choice closest to ``name``, or an empty string"""
    choices = list(choices)
    by_lower = {choice.lower(): choice for choice in choices}
    for choice in choices:  # "Relu" -> "nn.ReLU"
        by_lower.setdefault(choice.rsplit(".", 1)[-1].lower(), choice)
    if name.lower() in by_lower:
        return f" (did you mean {by_lower[name.lower()]!r}?)"
    close = difflib.get_close_matches(name, choices, n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _eval_node(node: ast.AST, depth: int) -> Any:
    if depth > MAX_EXPRESSION_DEPTH:
        raise ValueError(f"the expression is nested deeper than {MAX_EXPRESSION_DEPTH} levels")
    names, callables = safe_tables()
    if isinstance(node, ast.Constant):
        if node.value is Ellipsis or isinstance(node.value, (bytes, complex)):
            raise ValueError(f"the literal {node.value!r} is not allowed")
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        operand = _eval_node(node.operand, depth + 1)
        if isinstance(operand, bool) or not isinstance(operand, (int, float)):
            raise ValueError("a sign is only allowed before a number")
        return -operand if isinstance(node.op, ast.USub) else operand
    if isinstance(node, ast.List):
        return [_eval_node(item, depth + 1) for item in node.elts]
    if isinstance(node, ast.Tuple):
        return tuple(_eval_node(item, depth + 1) for item in node.elts)
    if isinstance(node, ast.Dict):
        result = {}
        for key_node, value_node in zip(node.keys, node.values):
            if key_node is None:
                raise ValueError("'**' unpacking is not allowed")
            key = _eval_node(key_node, depth + 1)
            if not isinstance(key, (str, int, float, bool, type(None), tuple)):
                raise ValueError(f"a dict key must be a literal, got {key!r}")
            result[key] = _eval_node(value_node, depth + 1)
        return result
    if isinstance(node, ast.Name):
        if node.id in names:
            return names[node.id]
        if node.id in callables:
            raise ValueError(f"{node.id!r} can only be called, as in {node.id}(...)")
        raise ValueError(
            f"unknown name {node.id!r}{suggest(node.id, names)}; allowed names are literals and {names_help()}"
        )
    if isinstance(node, ast.Attribute):
        dotted = _dotted_name(node)
        if dotted is not None and dotted in names:
            return names[dotted]
        shown = dotted if dotted is not None else _shown(node)
        raise ValueError(f"attribute access {shown!r} is not allowed{suggest(shown, names)}; allowed: {names_help()}")
    if isinstance(node, ast.Call):
        func = node.func.id if isinstance(node.func, ast.Name) else None
        if func not in callables:
            raise ValueError(f"calling {_shown(node.func)!r} is not allowed; only {sorted(callables)} can be called")
        if any(isinstance(arg, ast.Starred) for arg in node.args) or any(kw.arg is None for kw in node.keywords):
            raise ValueError("'*' and '**' unpacking are not allowed")
        if func == "dict" and node.args:
            raise ValueError("dict(...) takes keyword arguments only, as in dict(net_arch=[64, 64])")
        args = [_eval_node(arg, depth + 1) for arg in node.args]
        kwargs = {str(kw.arg): _eval_node(kw.value, depth + 1) for kw in node.keywords}
        if func == "dict":
            return kwargs
        for value in [*args, *kwargs.values()]:
            if isinstance(value, bool) or not isinstance(value, (int, float, list, tuple)):
                raise ValueError(f"{func}(...) takes numbers only, got {value!r}")
        try:  # the schedule constructors check their own arguments
            return callables[func](*args, **kwargs)
        except (TypeError, ValueError) as error:
            raise ValueError(f"bad arguments to {func}(...): {error}") from error
    for node_type, description in _NODE_NAMES.items():
        if isinstance(node, node_type):
            raise ValueError(description)
    raise ValueError(f"{type(node).__name__} expressions are not allowed")


def _shown(node: ast.AST) -> str:
    """Source text of a node, for messages (``ast.unparse`` only formats the tree, it runs nothing)."""
    text = ast.unparse(node)
    return text if len(text) <= 60 else text[:57] + "..."


def safe_eval(text: str) -> Any:
    """
    Parse a Python-literal string as the RL Zoo writes them in YAML files, without executing anything.

    ``"dict(net_arch=[400, 300], activation_fn=nn.ReLU)"`` gives ``{"net_arch": [400, 300], "activation_fn":
    torch.nn.ReLU}``. Allowed: numbers, strings, ``True``/``False``/``None``, lists, tuples, dicts,
    ``dict(key=value, ...)``, a sign before a number, the names of :data:`SAFE_NAMES` and calls of
    ``linear_schedule`` and the schedule classes with numbers. The string is parsed with :func:`ast.parse` and walked
    node by node: nothing is evaluated, imported or looked up outside that list.

    :param text: the expression
    :return: the value
    :raises ValueError: for anything else (names the offending part); :class:`HyperparamsError` callers add the file,
        entry and key
    """
    if not isinstance(text, str):
        raise TypeError(f"safe_eval parses strings, got {type(text).__name__}")
    if len(text) > MAX_EXPRESSION_CHARS:
        raise ValueError(f"the expression is longer than {MAX_EXPRESSION_CHARS} characters")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except (SyntaxError, ValueError, RecursionError, MemoryError) as error:
        detail = error.msg if isinstance(error, SyntaxError) else str(error) or type(error).__name__
        raise ValueError(f"not a valid expression ({detail}): {text!r}") from None
    return _eval_node(tree.body, 0)
