"""ROS 2 message definitions and an exact CDR codec, without rclpy.

* :class:`MessageLibrary` finds the installed ``share/<pkg>/msg/<Type>.msg`` files (as
  rosbag2 does, through ``AMENT_PREFIX_PATH``, then the Python prefix), builds the ``ros2msg``
  schema text of a type (its definition followed by every dependency, each once, after a
  line of 80 ``=`` and ``MSG: pkg/Type``), and reads its RIHS01 type hash from ``<Type>.json``.
* :meth:`MessageLibrary.codec` returns a :class:`Codec` that encodes a message (any object
  with the fields as attributes, an rclpy message, or a dict) to little-endian XCDR1 bytes of
  the exact length, and decodes such bytes to nested dicts. rclpy's own
  ``serialize_message`` returns the rmw's size *estimate* in these wheels, with uninitialised
  trailing bytes that strict readers reject; this codec does not.
"""

import json
import os
from pathlib import Path
import struct
import sys
from typing import Any, Dict, List, Optional, Tuple

from shimmy_ros.core.errors import ShimmyError

ENCAPSULATION_CDR_LE = b'\x00\x01\x00\x00'
SEPARATOR = '=' * 80

_PRIMITIVES = {
    'bool': '?', 'byte': 'B', 'char': 'B', 'uint8': 'B', 'int8': 'b', 'int16': 'h',
    'uint16': 'H', 'int32': 'i', 'uint32': 'I', 'int64': 'q', 'uint64': 'Q',
    'float32': 'f', 'float64': 'd',
}
_SCALAR = None       # field multiplicity markers
_SEQUENCE = -1


class DefinitionError(ShimmyError, LookupError):
    """A message definition was not found or could not be parsed."""


class CdrError(ShimmyError, ValueError):
    """Bytes could not be decoded (truncated or not matching the definition)."""


#: Definitions shipped with the package, searched last: tf2_msgs/msg/TFMessage, which the
#: ROS wheels on PyPI do not carry (a ROS install's own definition is found first).
SHIPPED_DEFINITIONS = Path(__file__).resolve().parent / 'definitions'


def _search_prefixes() -> List[Path]:
    prefixes = [Path(p) for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    for extra in (Path(sys.prefix), SHIPPED_DEFINITIONS):
        if extra not in prefixes:
            prefixes.append(extra)
    return prefixes


def _full_name(type_name: str) -> Tuple[str, str]:
    """'pkg/msg/Type' or 'pkg/Type' -> ('pkg', 'Type')."""
    parts = type_name.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise DefinitionError(f'message type must be pkg/msg/Type, got {type_name!r}')


class Codec:
    """Encoder and decoder of one message type (fields resolved recursively)."""

    def __init__(self, name: str, fields: List[tuple]):
        self.name = name
        # (field name, kind: 'prim' | 'string' | Codec, struct char, size, multiplicity)
        self.fields = fields

    # encoding ------------------------------------------------------------------------

    def encode(self, message: Any) -> bytes:
        """Encode ``message`` to CDR bytes (little endian, with encapsulation header)."""
        out = bytearray(ENCAPSULATION_CDR_LE)
        self._encode_into(message, out)
        return bytes(out)

    def _encode_into(self, msg, out: bytearray) -> None:
        get = msg.get if isinstance(msg, dict) else msg.__getattribute__
        for name, kind, char, size, count in self.fields:
            value = get(name)
            if count is _SCALAR:
                _write_one(out, kind, char, size, value)
                continue
            if count is _SEQUENCE:
                _align(out, 4)
                out += struct.pack('<I', len(value))
            elif len(value) != count:
                raise CdrError(f'{self.name}.{name} must have {count} elements, '
                               f'got {len(value)}')
            if kind == 'prim':
                if len(value):
                    _align(out, size)
                    if char == 'B' and isinstance(value, (bytes, bytearray)):
                        out += value
                    else:
                        out += struct.pack(f'<{len(value)}{char}', *value)
            else:
                for item in value:
                    _write_one(out, kind, char, size, item)

    # decoding ------------------------------------------------------------------------

    def decode(self, data: bytes) -> Dict[str, Any]:
        """Decode CDR bytes to a dict of fields (nested messages as dicts)."""
        if len(data) < 4 or data[1] != 1:
            raise CdrError(f'{self.name}: not little-endian CDR (header {bytes(data[:4])!r})')
        view = memoryview(data)[4:]
        try:
            value, pos = self._decode_from(view, 0)
        except (struct.error, IndexError, UnicodeDecodeError) as exc:
            raise CdrError(f'{self.name}: truncated or malformed CDR ({exc})') from None
        if len(view) - pos > 3:
            raise CdrError(f'{self.name}: {len(view) - pos} bytes left after the message')
        return value

    def _decode_from(self, view: memoryview, pos: int):
        result = {}
        for name, kind, char, size, count in self.fields:
            if count is _SCALAR:
                result[name], pos = _read_one(view, pos, kind, char, size)
                continue
            if count is _SEQUENCE:
                pos += (-pos) % 4
                (n,) = struct.unpack_from('<I', view, pos)
                pos += 4
            else:
                n = count
            if kind == 'prim':
                if n:
                    pos += (-pos) % size
                    if pos + n * size > len(view):
                        raise CdrError(f'{self.name}.{name}: sequence of {n} runs past the end')
                    result[name] = list(struct.unpack_from(f'<{n}{char}', view, pos))
                    pos += n * size
                else:
                    result[name] = []
            else:
                items = []
                for _ in range(n):
                    item, pos = _read_one(view, pos, kind, char, size)
                    items.append(item)
                result[name] = items
        return result, pos


def _align(out: bytearray, size: int) -> None:
    pad = (-(len(out) - 4)) % size
    if pad:
        out += b'\x00' * pad


def _write_one(out: bytearray, kind, char, size, value) -> None:
    if kind == 'prim':
        _align(out, size)
        if char == 'B' and isinstance(value, (bytes, bytearray)):
            out += value[:1]
        else:
            out += struct.pack('<' + char, value)
    elif kind == 'string':
        raw = value.encode('utf-8')
        _align(out, 4)
        out += struct.pack('<I', len(raw) + 1)
        out += raw
        out += b'\x00'
    else:
        kind._encode_into(value, out)


def _read_one(view: memoryview, pos: int, kind, char, size):
    if kind == 'prim':
        pos += (-pos) % size
        (value,) = struct.unpack_from('<' + char, view, pos)
        return value, pos + size
    if kind == 'string':
        pos += (-pos) % 4
        (n,) = struct.unpack_from('<I', view, pos)
        pos += 4
        if n == 0 or pos + n > len(view):
            raise CdrError(f'string of length {n} at offset {pos} runs past the end')
        return bytes(view[pos:pos + n - 1]).decode('utf-8'), pos + n
    return kind._decode_from(view, pos)


class MessageLibrary:
    """Installed message definitions, their schemas, type hashes and codecs (cached)."""

    def __init__(self, prefixes: Optional[List[Path]] = None):
        self.prefixes = prefixes if prefixes is not None else _search_prefixes()
        self._texts: Dict[str, str] = {}
        self._codecs: Dict[str, Codec] = {}

    def definition_path(self, type_name: str, suffix: str = '.msg') -> Path:
        """Path of ``share/<pkg>/msg/<Type><suffix>`` in the first prefix that has it."""
        pkg, typ = _full_name(type_name)
        for prefix in self.prefixes:
            candidate = prefix / 'share' / pkg / 'msg' / f'{typ}{suffix}'
            if candidate.is_file():
                return candidate
        raise DefinitionError(f'no definition of {pkg}/msg/{typ} ({typ}{suffix}) in '
                              f'{", ".join(str(p) for p in self.prefixes)}')

    def text(self, type_name: str) -> str:
        """The .msg text of a type, as installed."""
        pkg, typ = _full_name(type_name)
        key = f'{pkg}/{typ}'
        if key not in self._texts:
            self._texts[key] = self.definition_path(key).read_text(encoding='utf-8')
        return self._texts[key]

    def _fields(self, type_name: str) -> List[Tuple[str, str, Optional[int]]]:
        """(field name, resolved base type, multiplicity) of a type, constants skipped."""
        pkg, _ = _full_name(type_name)
        fields = []
        for raw in self.text(type_name).splitlines():
            line = raw.split('#', 1)[0].strip()
            if not line:
                continue
            parts = line.split()
            if len(parts) < 2 or '=' in parts[1] or (len(parts) > 2 and parts[2].startswith('=')):
                continue                                  # constant definition
            base, name = parts[0], parts[1]
            count = _SCALAR
            if base.endswith(']'):
                base, bracket = base[:-1].split('[', 1)
                count = _SEQUENCE if bracket == '' or bracket.startswith('<=') else int(bracket)
            if base.startswith('string<=') or base.startswith('wstring<='):
                base = base.split('<=', 1)[0]
            if base not in _PRIMITIVES and base != 'string':
                if base == 'wstring':
                    raise DefinitionError(f'{type_name}.{name}: wstring is not supported')
                if base == 'Header':
                    base = 'std_msgs/Header'
                elif '/' not in base:
                    base = f'{pkg}/{base}'
            fields.append((name, base, count))
        return fields

    def dependencies(self, type_name: str) -> List[str]:
        """Every message type a type depends on, recursively, each once, in first-use order."""
        order: List[str] = []

        def visit(name):
            for _, base, _ in self._fields(name):
                if '/' in base:
                    key = '/'.join(_full_name(base))
                    if key not in order:
                        order.append(key)
                        visit(key)
        visit(type_name)
        return order

    def schema(self, type_name: str) -> bytes:
        """The ros2msg schema data of a type, as rosbag2 writes it."""
        parts = [self.text(type_name)]
        for dep in self.dependencies(type_name):
            parts.append(f'{SEPARATOR}\nMSG: {dep}\n{self.text(dep)}')
        return '\n'.join(p.rstrip('\n') for p in parts).encode('utf-8') + b'\n'

    def type_hash(self, type_name: str) -> str:
        """The RIHS01 type hash of a type, from its installed .json description."""
        pkg, typ = _full_name(type_name)
        data = json.loads(self.definition_path(type_name, '.json').read_text(encoding='utf-8'))
        wanted = f'{pkg}/msg/{typ}'
        for entry in data.get('type_hashes', []):
            if entry.get('type_name') == wanted:
                return entry['hash_string']
        raise DefinitionError(f'no type hash for {wanted} in its .json description')

    def codec(self, type_name: str) -> Codec:
        """The CDR codec of a type (built once)."""
        key = '/'.join(_full_name(type_name))
        if key not in self._codecs:
            fields = []
            for name, base, count in self._fields(key):
                if base in _PRIMITIVES:
                    char = _PRIMITIVES[base]
                    fields.append((name, 'prim', char, struct.calcsize(char), count))
                elif base == 'string':
                    fields.append((name, 'string', '', 4, count))
                else:
                    fields.append((name, self.codec(base), '', 0, count))
            self._codecs[key] = Codec(key, fields)
        return self._codecs[key]
