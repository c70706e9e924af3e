"""Reading a study specification file: bounded, strict YAML, one clear error.

The file goes through :func:`shimmy_ros.core.formats.text.read_text` (a regular file only,
at most :data:`MAX_SPEC_BYTES`, strict UTF-8), then through the package's strict YAML
profile (:func:`shimmy_ros.core.formats.yaml_strict.load_strict_yaml`, as gear files):
YAML 1.2 decimal numbers (``0x10``, ``1:30``, ``1_000`` stay text, and are then refused where
a number is expected), booleans only ``true``/``false``, no timestamps, a key given twice
refused, integers of bounded length, nesting at most :data:`MAX_DEPTH` levels, no anchors or
aliases (a few lines of aliases expand to billions of nodes) and no explicit tags.
"""

from typing import Any

from shimmy_ros.core.errors import capped
from shimmy_ros.core.formats.text import read_text
from shimmy_ros.core.formats.yaml_strict import load_strict_yaml
from shimmy_ros.core.study.options import SpecError

#: Largest specification file accepted, bytes.
MAX_SPEC_BYTES = 1 << 20
#: Deepest nesting of mappings and lists.
MAX_DEPTH = 32


def load_yaml(text: str, source: str) -> Any:
    """The data of a YAML document by the strict profile; a SpecError naming the position."""
    return load_strict_yaml(text, source, _file_error, max_depth=MAX_DEPTH)


def read_spec_file(path) -> Any:
    """The data of a study specification file (see the module docstring for the limits)."""
    text = read_text(path, MAX_SPEC_BYTES, 'study specification', _file_error)
    return load_yaml(text, capped(str(path), 200))


def _file_error(message: str) -> SpecError:
    return SpecError('', message)
