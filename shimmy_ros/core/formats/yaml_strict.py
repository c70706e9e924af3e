"""A strict YAML profile for every YAML file the package reads (issue 18, item 8).

PyYAML's ``safe_load`` is YAML 1.1: ``0x10`` is 16, ``1:30`` is 90 (sexagesimal), ``yes`` and
``off`` are booleans, ``2024-01-02`` is a date, and a key given twice silently keeps the last
value. :func:`load_strict_yaml` reads the same syntax with YAML 1.2 scalars and refuses what
a hand-edited file should never mean by accident:

* numbers are decimal only, as in JSON and the YAML 1.2 core schema's decimal forms:
  ``12``, ``-3``, ``1.5``, ``1e-308``, ``.5``, ``+2.0``, ``.inf``, ``-.inf``, ``.nan``. Hex,
  octal, sexagesimal (``1:30``) and underscores (``1_000``) are strings, not numbers;
* booleans are ``true``/``false`` (any case form YAML 1.2 allows); ``yes``/``no``/``on``/``off``
  are strings; null is ``null``, ``~`` or nothing; dates are strings;
* a key given twice in one mapping is an error (naming the key's line and column);
* integers longer than :data:`MAX_INTEGER_DIGITS` digits, nesting deeper than ``max_depth``
  and (unless asked for) anchors and aliases are errors; explicit tags other than the
  plain ones (``!!binary``, ``!!set``, ``!!python/...``) are errors.

Errors are of the caller's class and name the source and the position (line and column,
1-based), never the file's content.
"""

import re
from typing import Any, Type

import yaml

from shimmy_ros.core.errors import capped, ShimmyError

#: Longest integer accepted, decimal digits (a 64-bit integer has at most 20).
MAX_INTEGER_DIGITS = 40
#: Deepest nesting of sequences and mappings accepted by default.
MAX_DEPTH = 32

_INT = re.compile(r'^[-+]?[0-9]+$')
_FLOAT = re.compile(r'^[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?$')
_INF = re.compile(r'^[-+]?\.(?:inf|Inf|INF)$')
_NAN = re.compile(r'^\.(?:nan|NaN|NAN)$')
_BOOL = re.compile(r'^(?:true|True|TRUE|false|False|FALSE)$')
_NULL = re.compile(r'^(?:~|null|Null|NULL|)$')

_TAG = 'tag:yaml.org,2002:'


class _Refused(yaml.YAMLError):
    """A construct the strict profile refuses, with its position."""

    def __init__(self, problem: str, mark):
        super().__init__(problem)
        self.problem = problem
        self.problem_mark = mark


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 decimal scalars, no duplicate keys, bounded depth."""

    max_depth = MAX_DEPTH
    allow_aliases = False

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent) and not self.allow_aliases:
            raise _Refused('an alias (*name) is not accepted here', self.peek_event().start_mark)
        event = self.peek_event()
        if isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            if getattr(event, 'anchor', None) is not None and not self.allow_aliases:
                raise _Refused('an anchor (&name) is not accepted here', event.start_mark)
            self._depth = getattr(self, '_depth', 0) + 1
            try:
                if self._depth > self.max_depth:
                    raise _Refused(f'nesting deeper than {self.max_depth} levels',
                                   event.start_mark)
                return super().compose_node(parent, index)
            finally:
                self._depth -= 1
        if isinstance(event, yaml.ScalarEvent) and event.anchor is not None and \
                not self.allow_aliases:
            raise _Refused('an anchor (&name) is not accepted here', event.start_mark)
        return super().compose_node(parent, index)

    def construct_mapping(self, node, deep=False):
        if not isinstance(node, yaml.MappingNode):
            raise _Refused('expected a mapping', node.start_mark)
        seen = set()
        for key_node, _ in node.value:
            if key_node.tag == _TAG + 'merge':
                raise _Refused('a merge key (<<) is not accepted here', key_node.start_mark)
            key = self.construct_object(key_node, deep=True)
            try:
                hash(key)
            except TypeError:
                raise _Refused('a mapping key must be a plain value', key_node.start_mark) \
                    from None
            if key in seen:
                raise _Refused('a key given twice in one mapping', key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def _construct_int(loader, node):
    text = loader.construct_scalar(node)
    digits = text.lstrip('+-')
    if len(digits) > MAX_INTEGER_DIGITS:
        raise _Refused(f'an integer of {len(digits)} digits (at most {MAX_INTEGER_DIGITS})',
                       node.start_mark)
    if not _INT.match(text):
        raise _Refused('not a decimal integer', node.start_mark)
    return int(text, 10)


def _construct_float(loader, node):
    text = loader.construct_scalar(node)
    if _INF.match(text):
        return float('-inf') if text.startswith('-') else float('inf')
    if _NAN.match(text):
        return float('nan')
    if not _FLOAT.match(text) or len(text) > 400:
        raise _Refused('not a decimal number', node.start_mark)
    return float(text)


def _construct_bool(loader, node):
    text = loader.construct_scalar(node)
    if not _BOOL.match(text):
        raise _Refused('not true or false', node.start_mark)
    return text.lower() == 'true'


def _refuse_tag(loader, node):
    raise _Refused('an explicit tag that is not accepted here', node.start_mark)


_StrictLoader.yaml_implicit_resolvers = {}
for _tag, _pattern, _first in (
        ('bool', _BOOL, list('tTfF')),
        ('int', _INT, list('-+0123456789')),
        ('float', _FLOAT, list('-+.0123456789')),
        ('float', _INF, list('-+.')),
        ('float', _NAN, ['.']),
        ('null', _NULL, ['~', 'n', 'N', ''])):
    _StrictLoader.add_implicit_resolver(_TAG + _tag, _pattern, _first)
_StrictLoader.yaml_constructors = {
    _TAG + 'null': yaml.SafeLoader.construct_yaml_null,
    _TAG + 'bool': _construct_bool,
    _TAG + 'int': _construct_int,
    _TAG + 'float': _construct_float,
    _TAG + 'str': yaml.SafeLoader.construct_yaml_str,
    _TAG + 'seq': yaml.SafeLoader.construct_yaml_seq,
    _TAG + 'map': yaml.SafeLoader.construct_yaml_map,
    None: _refuse_tag,
}


def _position(exc: yaml.YAMLError) -> str:
    mark = getattr(exc, 'problem_mark', None) or getattr(exc, 'context_mark', None)
    if mark is None:
        return ''
    return f' at line {mark.line + 1}, column {mark.column + 1}'


def _problem(exc: yaml.YAMLError) -> str:
    """What is wrong, without quoting the document (quoted tokens are cut to 3 characters)."""
    problem = getattr(exc, 'problem', None) or type(exc).__name__
    return capped(re.sub(r"'([^'\s]{4,})'", "'...'", str(problem)), 120)


def load_strict_yaml(text: str, source: str, error: Type[ShimmyError] = ShimmyError, *,
                     max_depth: int = MAX_DEPTH, allow_aliases: bool = False) -> Any:
    """The data of a YAML document under the strict profile (see the module docstring).

    ``source`` names the document in errors (a file path, ``'offered_qos_profiles'``).
    Raises ``error`` with one line: the source, the position and what is wrong.
    """
    loader = None
    try:
        loader = _StrictLoader(text)
        loader.max_depth = max_depth
        loader.allow_aliases = allow_aliases
        return loader.get_single_data()
    except yaml.reader.ReaderError as exc:
        raise error(f'{capped(source, 200)}: not YAML text (a control character, code '
                    f'{exc.character:#x}, at character {exc.position})') from None
    except yaml.YAMLError as exc:
        raise error(f'{capped(source, 200)}: not valid YAML{_position(exc)}: {_problem(exc)}') \
            from None
    except (ValueError, RecursionError, OverflowError, MemoryError) as exc:
        raise error(f'{capped(source, 200)}: not a YAML document this package reads '
                    f'({type(exc).__name__})') from None
    finally:
        if loader is not None:
            loader.dispose()
