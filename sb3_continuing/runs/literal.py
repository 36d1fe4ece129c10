"""Configs are data: the safe literal parser and the names a config may use for classes.

Nothing is evaluated: files are read with :func:`yaml.safe_load`; a ``policy_kwargs`` string
such as ``"dict(net_arch=[256, 256], activation_fn=nn.ReLU)"`` is parsed with :mod:`ast` into
literals, and names go through :data:`NAME_TABLE` (activation functions, norms, optimizers).
Anything else (a call other than ``dict``, an attribute that is not in the table, an operator)
is refused with a one-line :class:`ConfigError` naming the file.

>>> kwargs = parse_policy_kwargs("dict(net_arch=[32, 32], activation_fn=nn.Tanh)")
>>> kwargs["net_arch"], kwargs["activation_fn"].__name__
([32, 32], 'Tanh')
"""

from __future__ import annotations

import ast
from collections.abc import Mapping
from typing import Any

from torch import nn, optim


class ConfigError(ValueError):
    """A config that cannot be used; the message is one line and names the file and the key."""


# ----------------------------------------------------------------------------- name table
def _names(module_prefixes: tuple[str, ...], classes: list[type]) -> dict[str, type]:
    table: dict[str, type] = {}
    for cls in classes:
        for prefix in module_prefixes:
            table[f"{prefix}{cls.__name__}"] = cls
    return table


_ACTIVATIONS: list[type] = [
    nn.ReLU,
    nn.Tanh,
    nn.ELU,
    nn.LeakyReLU,
    nn.SiLU,
    nn.GELU,
    nn.Sigmoid,
    nn.Softplus,
    nn.Mish,
    nn.Identity,
]
_NORMS: list[type] = [nn.LayerNorm, nn.BatchNorm1d, nn.RMSNorm]
_OPTIMIZERS: list[type] = [optim.Adam, optim.AdamW, optim.SGD, optim.RMSprop]

#: Names a config may use for classes (activation functions, norms, optimizers). The bare class
#: name (``ReLU``) is accepted inside a ``policy_kwargs`` expression and for class-valued keys.
NAME_TABLE: dict[str, type] = {
    **_names(("nn.", "th.nn.", "torch.nn.", ""), _ACTIVATIONS + _NORMS),
    **_names(("optim.", "th.optim.", "torch.optim.", ""), _OPTIMIZERS),
}
#: Canonical name written back to ``config.yml`` for each class.
CANONICAL_NAME: dict[type, str] = {
    **{cls: f"nn.{cls.__name__}" for cls in _ACTIVATIONS + _NORMS},
    **{cls: f"th.optim.{cls.__name__}" for cls in _OPTIMIZERS},
}
#: ``policy_kwargs`` keys whose value is a class; a string value there must be in the table.
CLASS_KEYS: frozenset[str] = frozenset({"activation_fn", "optimizer_class", "norm_class"})
_DOTTED_PREFIXES = ("nn.", "th.nn.", "torch.nn.", "optim.", "th.optim.", "torch.optim.")


def _accepted_names() -> str:
    return ", ".join(sorted(n for n in NAME_TABLE if n.startswith(("nn.", "th.optim."))))


# ------------------------------------------------------------------- literal parsing (no eval)
def parse_literal(text: str, where: str = "<string>") -> Any:
    """Parse a Python literal expression without evaluating it.

    Accepted: numbers, strings, ``True``/``False``/``None``, lists, tuples, dicts,
    ``dict(key=value, ...)``, unary minus, and names of :data:`NAME_TABLE`.

    >>> parse_literal("dict(net_arch=dict(pi=[64], qf=[64, 64]), log_std_init=-3)")
    {'net_arch': {'pi': [64], 'qf': [64, 64]}, 'log_std_init': -3}

    :param text: the expression.
    :param where: file and key, for the error message.
    :raises ConfigError: for anything that is not a literal.
    """
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ConfigError(f"{where}: cannot parse {text!r}: {exc.msg}") from None
    return _literal(tree.body, text, where)


def _literal(node: ast.AST, text: str, where: str) -> Any:
    if isinstance(node, ast.Constant) and isinstance(
        node.value, (int, float, str, bool, type(None))
    ):
        return node.value
    if isinstance(node, ast.List | ast.Tuple):
        return [_literal(e, text, where) for e in node.elts]
    if isinstance(node, ast.Dict):
        out = {}
        for k, v in zip(node.keys, node.values, strict=False):
            if k is None:
                break
            out[_literal(k, text, where)] = _literal(v, text, where)
        else:
            return out
    if (
        isinstance(node, ast.UnaryOp)
        and isinstance(node.op, ast.USub | ast.UAdd)
        and isinstance(node.operand, ast.Constant)
        and isinstance(node.operand.value, int | float)
        and not isinstance(node.operand.value, bool)
    ):
        value = node.operand.value
        return -value if isinstance(node.op, ast.USub) else value
    if (
        isinstance(node, ast.Call)
        and isinstance(node.func, ast.Name)
        and node.func.id == "dict"
        and not node.args
        and all(kw.arg is not None for kw in node.keywords)
    ):
        return {str(kw.arg): _literal(kw.value, text, where) for kw in node.keywords}
    if isinstance(node, ast.Name | ast.Attribute):
        name = ast.unparse(node)
        if name in NAME_TABLE:
            return NAME_TABLE[name]
        raise ConfigError(
            f"{where}: unknown name {name!r} in {text!r}; accepted names: {_accepted_names()}"
        )
    raise ConfigError(
        f"{where}: {ast.unparse(node)!r} in {text!r} is not a literal; configs are data, not code "
        "(accepted: numbers, strings, lists, dicts, dict(...), and names such as nn.ReLU)"
    )


def parse_policy_kwargs(value: Any, where: str = "policy_kwargs") -> dict[str, Any]:
    """``policy_kwargs`` from a YAML mapping or a literal string, with classes resolved.

    :param value: a mapping, or a string such as ``"dict(net_arch=[256, 256])"``.
    :param where: file and key, for error messages.
    :raises ConfigError: for code, unknown names, or a value that is not a mapping.
    """
    if value is None:
        return {}
    if isinstance(value, str):
        value = parse_literal(value, where)
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where}: policy_kwargs must be a mapping, got {value!r}")
    return {str(k): _resolve_classes(str(k), v, where) for k, v in value.items()}


def _resolve_classes(key: str, value: Any, where: str) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _resolve_classes(str(k), v, where) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_resolve_classes(key, v, where) for v in value]
    if isinstance(value, str) and (key in CLASS_KEYS or value.startswith(_DOTTED_PREFIXES)):
        if value in NAME_TABLE:
            return NAME_TABLE[value]
        if key in CLASS_KEYS:
            raise ConfigError(
                f"{where}: unknown {key} {value!r}; accepted names: {_accepted_names()}"
            )
        if value.startswith(_DOTTED_PREFIXES):
            raise ConfigError(
                f"{where}: unknown name {value!r} in {key}; accepted names: {_accepted_names()}"
            )
    return value


def to_data(value: Any) -> Any:
    """Classes back to their canonical names, so a resolved config can be written as YAML."""
    if isinstance(value, Mapping):
        return {str(k): to_data(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_data(v) for v in value]
    if isinstance(value, type):
        if value in CANONICAL_NAME:
            return CANONICAL_NAME[value]
        return f"{value.__module__}.{value.__qualname__}"
    return value


def require_mapping(value: Any, where: str) -> dict[str, Any]:
    """``value`` as a dict with string keys (None: empty); anything else is a ConfigError."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where}: expected a mapping, got {type(value).__name__} {value!r}")
    return {str(k): v for k, v in value.items()}
