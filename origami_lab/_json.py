"""Strict JSON for the kit's own files (calibrations, recording headers).

:func:`loads` is :func:`json.loads` with its work bounded and every failure turned into a
:class:`JSONTextError` whose message a reader can act on (the caller adds the file name):
text that is not JSON (line and column), arrays or objects nested deeper than
:data:`MAX_DEPTH`, integers longer than :data:`MAX_INT_DIGITS` digits (which would
otherwise overflow a float or hit Python's integer-string limit deep inside the parser).
"""

from __future__ import annotations

import json

#: Deepest nesting of arrays and objects read; the kit's files nest 4 levels.
MAX_DEPTH = 32
#: Longest integer read [digits]; the kit's largest, a 32-bit board id, has 10.
MAX_INT_DIGITS = 30


class JSONTextError(ValueError):
    """Text that is not JSON the kit reads; the message says where and why."""


class _LongInteger(Exception):
    def __init__(self, digits: str) -> None:
        self.digits = digits


def _int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_INT_DIGITS:
        raise _LongInteger(text)
    return int(text)


def _depth(doc) -> int:
    """Nesting depth of arrays and objects in ``doc`` (0 for a scalar), without recursion."""
    deepest, stack = 0, [(doc, 1)]
    while stack:
        node, level = stack.pop()
        if isinstance(node, (list, dict)):
            deepest = max(deepest, level)
            if level > MAX_DEPTH:
                break
            items = node.values() if isinstance(node, dict) else node
            stack.extend((child, level + 1) for child in items)
    return deepest


def loads(text: str):
    """Parse ``text`` as JSON; raise :class:`JSONTextError` for anything it cannot hold."""
    deep = f"arrays or objects nested deeper than {MAX_DEPTH} levels"
    try:
        doc = json.loads(text, parse_int=_int)
    except json.JSONDecodeError as e:
        raise JSONTextError(
            f"not valid JSON (truncated or corrupt?) at line {e.lineno}, column {e.colno}: {e.msg}"
        ) from None
    except RecursionError:
        raise JSONTextError(deep) from None
    except _LongInteger as e:
        line = text.count("\n", 0, max(text.find(e.digits), 0)) + 1
        n = len(e.digits.lstrip("-"))
        raise JSONTextError(
            f"line {line}: an integer of {n} digits (at most {MAX_INT_DIGITS} are read)"
        ) from None
    if _depth(doc) > MAX_DEPTH:
        raise JSONTextError(deep)
    return doc
