"""The arithmetic expressions of linked parameters (``[parameters.set]`` of a study
file): numbers, ``+ - * / **``, ``sqrt``, ``exp``, ``log``, ``pi``, the parameter's
name and ``base``, parsed once and checked, evaluated without ``eval``."""

from __future__ import annotations

import ast
import math
import operator
from dataclasses import dataclass
from typing import Any

_OPERATORS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
              ast.Div: operator.truediv, ast.Pow: operator.pow, ast.USub: operator.neg,
              ast.UAdd: operator.pos}
_FUNCTIONS = {"sqrt": math.sqrt, "exp": math.exp, "log": math.log}
_CONSTANTS = {"pi": math.pi}
#: Names an expression reserves (its functions and constants, and ``base``): no linked
#: parameter may take one.
RESERVED_NAMES = frozenset({"base", *_CONSTANTS, *_FUNCTIONS})


@dataclass(frozen=True)
class Expression:
    """An arithmetic expression of a linked parameter: numbers, ``+ - * / **``,
    ``sqrt``, ``exp``, ``log``, ``pi``, the parameter's name and ``base`` (the base
    model's value at the key path being set).

    Examples
    --------
    >>> Expression.parse("base * (r / 0.5)**2", {"r", "base"}).evaluate({"r": 0.25, "base": 8.0})
    2.0
    """

    text: str
    tree: ast.Expression

    @classmethod
    def parse(cls, text: Any, names: set[str]) -> "Expression":
        """Parse and check ``text``; ``names`` are the variables it may use."""
        if isinstance(text, bool) or not isinstance(text, (str, int, float)):
            raise ValueError(f"expected an expression (string) or a number, found {text!r}")
        source = repr(float(text)) if not isinstance(text, str) else text
        try:
            tree = ast.parse(source, mode="eval")
        except SyntaxError as exc:
            raise ValueError(f"{source!r} is not an expression: {exc.msg}") from None
        for node in ast.walk(tree):
            if isinstance(node, ast.Name):
                if node.id not in names | set(_CONSTANTS) | set(_FUNCTIONS):
                    raise ValueError(f"{source!r}: unknown name {node.id!r}; expected "
                                     + ", ".join(sorted(names | set(_CONSTANTS))))
            elif isinstance(node, ast.Call):
                if not (isinstance(node.func, ast.Name) and node.func.id in _FUNCTIONS
                        and len(node.args) == 1 and not node.keywords):
                    raise ValueError(f"{source!r}: only {', '.join(_FUNCTIONS)} of one "
                                     "argument may be called")
            elif isinstance(node, ast.Constant):
                if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                    raise ValueError(f"{source!r}: only numbers may appear, found "
                                     f"{node.value!r}")
            elif not isinstance(node, (ast.Expression, ast.BinOp, ast.UnaryOp, ast.Load,
                                       *_OPERATORS)):
                raise ValueError(f"{source!r}: {type(node).__name__} is not allowed; use "
                                 "numbers, names, + - * / ** and parentheses")
        return cls(text=source, tree=tree)

    @property
    def names(self) -> set[str]:
        """The variables the expression uses."""
        return {n.id for n in ast.walk(self.tree) if isinstance(n, ast.Name)} \
            - set(_CONSTANTS) - set(_FUNCTIONS)

    def evaluate(self, variables: dict[str, float]) -> float:
        def value(node):
            if isinstance(node, ast.Expression):
                return value(node.body)
            if isinstance(node, ast.Constant):
                return float(node.value)
            if isinstance(node, ast.Name):
                return float(variables.get(node.id, _CONSTANTS.get(node.id, math.nan)))
            if isinstance(node, ast.UnaryOp):
                return _OPERATORS[type(node.op)](value(node.operand))
            if isinstance(node, ast.Call):
                return _FUNCTIONS[node.func.id](value(node.args[0]))
            return _OPERATORS[type(node.op)](value(node.left), value(node.right))

        return float(value(self.tree))
