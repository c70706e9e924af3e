"""Reading a study specification: the error type and typed getters that name the bad key.

Every check raises :class:`SpecError` with the dotted key path
(``monte_carlo.parameters.aircraft_mass_kg.tolerance``) and the offending value, so that a
bad specification is refused before any work starts and the message says where.
"""

import math
from typing import Any, Iterable, Mapping, Optional, Sequence

from shimmy_ros.core.errors import brief, ShimmyError

__all__ = ['SpecError', 'brief', 'join', 'mapping', 'number', 'check_number', 'numbers',
           'choice', 'boolean']

_MISSING = object()


class SpecError(ShimmyError, ValueError):
    """A study specification is invalid; ``key`` is the dotted path of the bad entry."""

    def __init__(self, key: str, message: str):
        super().__init__(f'{key}: {message}' if key else message, 'study_spec')
        self.key = key


def join(where: str, key: Any) -> str:
    """The dotted path of ``key`` below ``where`` (list indices as ``[i]``)."""
    if isinstance(key, int):
        return f'{where}[{key}]'
    return f'{where}.{key}' if where else str(key)


def mapping(value: Any, where: str, allowed: Iterable[str] = (),
            required: Iterable[str] = ()) -> Mapping[str, Any]:
    """Check that ``value`` is a mapping with only ``allowed`` keys and every ``required`` one."""
    if not isinstance(value, Mapping):
        raise SpecError(where, f'expected a mapping, got {_show(value)}')
    allowed = list(allowed)
    if allowed:
        unknown = [k for k in value if k not in allowed]
        if unknown:
            raise SpecError(join(where, unknown[0]),
                            f'unknown key (known: {", ".join(allowed)})')
    for key in required:
        if key not in value:
            raise SpecError(join(where, key), 'missing (required)')
    return value


def number(container: Mapping[str, Any], key: str, where: str, default: Any = _MISSING,
           minimum: Optional[float] = None, exclusive: bool = False,
           integer: bool = False) -> Any:
    """Read a finite number, or ``default`` when absent; optionally bounded or integral."""
    path = join(where, key)
    if key not in container:
        if default is _MISSING:
            raise SpecError(path, 'missing (required)')
        return default
    value = container[key]
    return check_number(value, path, minimum, exclusive, integer)


def check_number(value: Any, path: str, minimum: Optional[float] = None,
                 exclusive: bool = False, integer: bool = False) -> Any:
    """Validate one number; see :func:`number`.

    Text is not a number (the strict reader reads ``1e5`` as a number, ``0x10`` as text);
    an integer of more than 64 bits is refused.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SpecError(path, f'must be a number, got {_show(value)}')
    if isinstance(value, int) and value.bit_length() > 64:
        raise SpecError(path, f'must be a number of reasonable size, got an integer of '
                              f'{value.bit_length()} bits')
    if not math.isfinite(value):
        raise SpecError(path, f'must be finite, got {value!r}')
    if integer and value != int(value):
        raise SpecError(path, f'must be a whole number, got {value!r}')
    if minimum is not None:
        if exclusive and not value > minimum:
            raise SpecError(path, f'must be greater than {minimum:g}, got {value!r}')
        if not exclusive and not value >= minimum:
            raise SpecError(path, f'must be at least {minimum:g}, got {value!r}')
    return int(value) if integer else float(value)


def numbers(container: Mapping[str, Any], key: str, where: str, default: Any = _MISSING,
            minimum: Optional[float] = None, exclusive: bool = False) -> Sequence[float]:
    """Read a non-empty list of finite numbers; a single number counts as a list of one."""
    path = join(where, key)
    if key not in container:
        if default is _MISSING:
            raise SpecError(path, 'missing (required)')
        return default
    value = container[key]
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [value]
    if not isinstance(value, (list, tuple)) or not value:
        raise SpecError(path, f'must be a non-empty list of numbers, got {_show(value)}')
    return [check_number(v, join(path, i), minimum, exclusive) for i, v in enumerate(value)]


def choice(container: Mapping[str, Any], key: str, where: str, choices: Sequence[str],
           default: Any = _MISSING) -> str:
    """One of ``choices`` (strings)."""
    path = join(where, key)
    if key not in container:
        if default is _MISSING:
            raise SpecError(path, f'missing (one of {", ".join(choices)})')
        return default
    value = container[key]
    if value not in choices:
        raise SpecError(path, f'must be one of {", ".join(choices)}, got {_show(value)}')
    return value


def boolean(container: Mapping[str, Any], key: str, where: str, default: bool) -> bool:
    """true or false."""
    value = container.get(key, default)
    if not isinstance(value, bool):
        raise SpecError(join(where, key), f'must be true or false, got {_show(value)}')
    return value


def _show(value: Any) -> str:
    return brief(value, 80)
