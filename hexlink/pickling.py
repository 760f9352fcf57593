"""Pickling and copying for the frozen dataclasses of the control laws.

mypyc (setup.py) compiles a dataclass into a native class without a ``__dict__``; pickle
and :mod:`copy` then restore it attribute by attribute through ``__setattr__``, which a
frozen dataclass refuses. Rebuilding the object by calling its class with its init fields
works in the compiled and the interpreted build alike: each class's ``__reduce__`` returns
:func:`reduce_by_init`.
"""

from __future__ import annotations

import dataclasses
from typing import Any

__all__ = ["reduce_by_init"]


def reduce_by_init(obj: Any) -> tuple[type, tuple[Any, ...]]:
    """``__reduce__`` of a dataclass: its class and its init fields, in order (derived fields
    are computed again by ``__post_init__``)."""
    values = tuple(getattr(obj, f.name) for f in dataclasses.fields(obj) if f.init)
    return type(obj), values
