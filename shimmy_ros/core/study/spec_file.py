"""Reading a study specification file: bounded, strict YAML, one clear error.

The file goes through :func:`shimmy_ros.core.formats.text.read_text` (a regular file only,
at most :data:`MAX_SPEC_BYTES`, strict UTF-8), then through a strict YAML profile:

* YAML 1.2 numbers: ``25``, ``-1.5``, ``1e5``, ``.inf``; no YAML 1.1 forms (``0x10``,
  ``0o7``, ``1:30``, ``1_000`` stay text, and are then refused where a number is expected);
  integers of at most :data:`MAX_INT_DIGITS` digits; booleans only ``true``/``false``;
  no timestamps;
* a key given twice in one mapping is refused (PyYAML keeps the last one silently);
* nesting at most :data:`MAX_DEPTH` levels, at most :data:`MAX_NODES` nodes, no anchors or
  aliases (a few lines of aliases expand to billions of nodes).

The parser is :func:`load_yaml`: a package-wide strict loader can replace it in one line.
"""

import re
from typing import Any

import yaml

from shimmy_ros.core.errors import capped
from shimmy_ros.core.formats.text import read_text
from shimmy_ros.core.study.options import SpecError

#: Largest specification file accepted, bytes.
MAX_SPEC_BYTES = 1 << 20
#: Deepest nesting of mappings and lists.
MAX_DEPTH = 32
#: Most YAML nodes (scalars, mappings, lists) in one specification.
MAX_NODES = 200_000
#: Longest integer, digits.
MAX_INT_DIGITS = 30

_INT = re.compile(r'^[-+]?[0-9]+$')
_FLOAT = re.compile(r'^[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?$'
                    r'|^[-+]?\.(inf|Inf|INF)$|^\.(nan|NaN|NAN)$')
_BOOL = re.compile(r'^(true|True|TRUE|false|False|FALSE)$')
_NULL = re.compile(r'^(~|null|Null|NULL|)$')


_BASE = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)     # libyaml's parser when present


class _StrictLoader(_BASE):
    """SafeLoader with the YAML 1.2 core schema's scalars and duplicate keys refused."""


_StrictLoader.yaml_implicit_resolvers = {}
for _tag, _regexp, _first in (
        ('tag:yaml.org,2002:bool', _BOOL, 'tTfF'),
        ('tag:yaml.org,2002:int', _INT, '-+0123456789'),
        ('tag:yaml.org,2002:float', _FLOAT, '-+0123456789.'),
        ('tag:yaml.org,2002:null', _NULL, ['~', 'n', 'N', ''])):
    _StrictLoader.add_implicit_resolver(_tag, _regexp, list(_first))


def _construct_int(loader, node):
    text = loader.construct_scalar(node)
    digits = len(text.lstrip('+-'))
    if digits > MAX_INT_DIGITS:
        raise yaml.constructor.ConstructorError(
            None, None, f'an integer of {digits} digits (at most {MAX_INT_DIGITS})',
            node.start_mark)
    return int(text, 10)


def _construct_float(loader, node):
    text = loader.construct_scalar(node).lower()
    if text.endswith('inf'):
        return float('-inf') if text.startswith('-') else float('inf')
    if text.endswith('nan'):
        return float('nan')
    return float(text)


def _construct_mapping(loader, node):
    loader.flatten_mapping(node)
    out = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            hash(key)
        except TypeError:
            raise yaml.constructor.ConstructorError(
                None, None, 'a mapping key that is not a plain value',
                key_node.start_mark) from None
        if key in out:
            raise yaml.constructor.ConstructorError(
                None, None, f'the key {capped(repr(key), 60)} is given twice',
                key_node.start_mark)
        out[key] = loader.construct_object(value_node, deep=True)
    return out


_StrictLoader.add_constructor('tag:yaml.org,2002:int', _construct_int)
_StrictLoader.add_constructor('tag:yaml.org,2002:float', _construct_float)
_StrictLoader.add_constructor('tag:yaml.org,2002:map', _construct_mapping)
_StrictLoader.add_constructor('tag:yaml.org,2002:timestamp', None)


def _where(mark) -> str:
    return f'line {mark.line + 1}, column {mark.column + 1}' if mark is not None else ''


def _check_shape(text: str, source: str) -> None:
    """Depth, node count and aliases from the event stream (iterative: no recursion)."""
    depth = nodes = 0
    for event in yaml.parse(text, Loader=_StrictLoader):
        if isinstance(event, (yaml.AliasEvent,)) or getattr(event, 'anchor', None):
            raise SpecError('', f'{source}: anchors and aliases are not accepted in a study '
                                f'specification ({_where(event.start_mark)})')
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > MAX_DEPTH:
                raise SpecError('', f'{source}: nested deeper than {MAX_DEPTH} levels '
                                    f'({_where(event.start_mark)})')
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1
        if isinstance(event, yaml.NodeEvent):
            nodes += 1
            if nodes > MAX_NODES:
                raise SpecError('', f'{source}: more than {MAX_NODES} YAML nodes')


def load_yaml(text: str, source: str) -> Any:
    """The data of a YAML document by the strict profile; SpecError naming the position."""
    try:
        _check_shape(text, source)
        return yaml.load(text, Loader=_StrictLoader)  # noqa: S506 - a SafeLoader subclass
    except SpecError:
        raise
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        problem = exc.problem or exc.context or 'not valid YAML'
        if problem.startswith('could not determine a constructor'):
            problem = 'a tag this specification does not accept'
        raise SpecError('', f'{source}: not a valid specification: {capped(problem, 100)} '
                            f'({_where(mark)})') from None
    except yaml.YAMLError as exc:
        raise SpecError('', f'{source}: not valid YAML ({type(exc).__name__})') from None
    except (ValueError, RecursionError, OverflowError, MemoryError) as exc:
        raise SpecError('', f'{source}: not a valid specification '
                            f'({type(exc).__name__})') from None


def read_spec_file(path) -> Any:
    """The data of a study specification file (see the module docstring for the limits)."""
    text = read_text(path, MAX_SPEC_BYTES, 'study specification', _file_error)
    return load_yaml(text, capped(str(path), 200))


def _file_error(message: str) -> SpecError:
    return SpecError('', message)
