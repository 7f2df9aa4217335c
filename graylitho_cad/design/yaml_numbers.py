"""Numbers and booleans in recipes (and every YAML file graylitho-cad reads) follow the YAML 1.2
core schema, not PyYAML's YAML 1.1 rules.

YAML 1.1 reads ``015`` as octal 13, ``08`` as a string and ``1:30`` as the base-60 number 90: a
recipe would silently say something else than its author meant. Here:

- an integer is ``[-+]?[0-9]+`` and always **decimal**, leading zeros included (``015`` is 15,
  ``08`` is 8); ``0o17`` is octal and ``0x1F`` hexadecimal, as in YAML 1.2;
- a float is ``[-+]?(.5 | 5 | 5. | 5.5)`` with an optional exponent (``1e-3`` is a number, as
  in YAML 1.2), or ``.inf``, ``-.inf``, ``.nan``;
- anything else (``1:30``, ``1_000``, ``0b11``) is a string, which a length or count refuses
  with a clear message;
- an integer of more than :data:`MAX_DIGITS` digits is an error naming its line;
- a boolean is ``true`` or ``false`` (``True``, ``TRUE``, ``False``, ``FALSE``) only: YAML 1.1's
  ``yes``, ``no``, ``on``, ``off`` are strings (``mirror: no`` is not ``False``).

>>> import yaml
>>> class L(yaml.SafeLoader): pass
>>> use_yaml12_numbers(L)
>>> yaml.load("[015, 08, 010, 1:30, 1e3, 0x1F, 0o17, no, on, true]", Loader=L)
[15, 8, 10, '1:30', 1000.0, 31, 15, 'no', 'on', True]
>>> load_yaml12("{gray: 010, ok: yes}")
{'gray': 10, 'ok': 'yes'}
"""

from __future__ import annotations

import re

import yaml

INT_TAG = "tag:yaml.org,2002:int"
FLOAT_TAG = "tag:yaml.org,2002:float"
BOOL_TAG = "tag:yaml.org,2002:bool"
TIMESTAMP_TAG = "tag:yaml.org,2002:timestamp"

#: Longest integer accepted, in digits (Python refuses to convert more than 4300).
MAX_DIGITS = 1000

_INT = re.compile(r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$")
_BOOL = re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$")
_FLOAT = re.compile(r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
                    r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$")


def use_yaml12_numbers(loader: type[yaml.SafeLoader] | type[yaml.CSafeLoader]) -> None:
    """Make ``loader`` (a SafeLoader subclass) read ints, floats and booleans by the YAML 1.2
    core schema, which has no timestamps: ``2025-01-30`` is the text it reads as (and an
    impossible date such as ``2025-02-30`` no error of Python's)."""
    loader.yaml_implicit_resolvers = {
        first: [(tag, regexp) for tag, regexp in resolvers
                if tag not in (INT_TAG, FLOAT_TAG, BOOL_TAG, TIMESTAMP_TAG)]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()}
    loader.add_implicit_resolver(INT_TAG, _INT, list("-+0123456789"))
    loader.add_implicit_resolver(FLOAT_TAG, _FLOAT, list("-+.0123456789"))
    loader.add_implicit_resolver(BOOL_TAG, _BOOL, list("tTfF"))
    loader.add_constructor(INT_TAG, construct_int)
    loader.add_constructor(FLOAT_TAG, construct_float)
    loader.add_constructor(TIMESTAMP_TAG, _timestamp_text)


def _timestamp_text(loader, node):
    """A date or time is the text it is written as (YAML 1.2 has no timestamps)."""
    return str(loader.construct_scalar(node))


def construct_int(loader, node) -> int:
    """A YAML 1.2 integer: decimal (leading zeros allowed), ``0o`` octal or ``0x`` hex."""
    text = str(loader.construct_scalar(node)).strip()
    if not _INT.match(text):
        raise yaml.constructor.ConstructorError(
            None, None, f"{_short(text)} is not an integer", node.start_mark)
    if len(text) > MAX_DIGITS:
        raise yaml.constructor.ConstructorError(
            None, None, f"an integer of {len(text)} digits is too long (at most {MAX_DIGITS})",
            node.start_mark)
    if text.startswith("0o"):
        return int(text[2:], 8)
    if text.startswith("0x"):
        return int(text[2:], 16)
    return int(text, 10)


def construct_float(loader, node) -> float:
    """A YAML 1.2 float (``1.5``, ``1e-3``, ``.inf``, ``.nan``)."""
    text = str(loader.construct_scalar(node)).strip()
    if not _FLOAT.match(text) and not _INT.match(text):
        raise yaml.constructor.ConstructorError(
            None, None, f"{_short(text)} is not a number", node.start_mark)
    if len(text) > MAX_DIGITS:
        raise yaml.constructor.ConstructorError(
            None, None, f"a number of {len(text)} characters is too long", node.start_mark)
    lowered = text.lower()
    if lowered.endswith(".inf"):
        return float("-inf") if lowered.startswith("-") else float("inf")
    if lowered == ".nan":
        return float("nan")
    if _INT.match(text) and text[:2] in ("0o", "0x"):
        return float(construct_int(loader, node))
    return float(text)


def _short(text: str, limit: int = 40) -> str:
    return repr(text if len(text) <= limit else text[:limit] + "…")


class _Loader12(yaml.SafeLoader):
    """A safe loader of the YAML 1.2 core schema (see the module doc)."""


use_yaml12_numbers(_Loader12)

_FastLoader12: type[yaml.CSafeLoader] | None = None
if getattr(yaml, "__with_libyaml__", False):
    class _CLoader12(yaml.CSafeLoader):
        """The same schema on libyaml's parser, several times faster on long files."""

    use_yaml12_numbers(_CLoader12)
    _FastLoader12 = _CLoader12


def load_yaml12(text):
    """``yaml.safe_load`` by the YAML 1.2 core schema: text or a stream in, Python values out.

    Parsed by libyaml when PyYAML has it; a text it refuses is parsed again by PyYAML's own
    parser, so that errors (their messages and lines) are PyYAML's whichever parsed.
    """
    if _FastLoader12 is not None:
        if not isinstance(text, (str, bytes)):
            text = text.read()
        try:
            return yaml.load(text, Loader=_FastLoader12)  # noqa: S506 (a SafeLoader subclass)
        except (yaml.YAMLError, RecursionError):
            pass
    return yaml.load(text, Loader=_Loader12)  # noqa: S506 (a SafeLoader subclass)
