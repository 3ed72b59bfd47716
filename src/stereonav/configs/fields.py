"""A config dataclass's fields with their docstrings: what ``stereonav train --model-options`` prints.

Each field is documented by the string literal right below it (the attribute-docstring
convention every config here follows); :func:`field_docs` reads those from the source, walking
the base classes, so the help and the code cannot disagree.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import textwrap
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class FieldDoc:
    name: str
    type: str
    default: Any
    doc: str


def _docstrings(cls: type) -> dict[str, str]:
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    except (OSError, TypeError):  # no source (a frozen app, a class made at run time)
        return {}
    body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
    docs: dict[str, str] = {}
    for node, after in zip(body, body[1:]):
        if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                and isinstance(after.value.value, str)):
            docs[node.target.id] = inspect.cleandoc(after.value.value)
    return docs


def field_docs(cls: type) -> list[FieldDoc]:
    """The init fields of dataclass ``cls`` in order, each with its default and docstring ("" if none)."""
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls!r} is not a dataclass")
    docs: dict[str, str] = {}
    for base in reversed(cls.__mro__):  # a subclass's docstring wins over its base's
        if dataclasses.is_dataclass(base):
            docs.update(_docstrings(base))
    out = []
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            default = None
        type_name = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
        out.append(FieldDoc(f.name, type_name, default, docs.get(f.name, "")))
    return out


def format_field_docs(fields: list[FieldDoc], skip: tuple[str, ...] = (), width: int = 100) -> str:
    """``name = default  (type)`` then the docstring indented, one block per field."""
    lines = []
    for f in fields:
        if f.name in skip:
            continue
        default = f.default.to_dict() if hasattr(f.default, "to_dict") else f.default
        lines.append(f"{f.name} = {default!r}  ({f.type})")
        for para in (f.doc or "(undocumented)").split("\n\n"):
            lines.append(textwrap.fill(" ".join(para.split()), width, initial_indent="    ", subsequent_indent="    "))
    return "\n".join(lines)
