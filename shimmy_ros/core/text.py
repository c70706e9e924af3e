"""Text for humans that the package generates: counts with their noun, runways, modes.

One place for the grammar of log lines and tool output: ``plural(1, 'topic')`` is
'1 topic', ``plural(3, 'topic')`` '3 topics'; a runway is named with its article ('a flat
runway', 'an ISO 8608 class C runway'); the time modes are named as the README names
them (real time, lockstep, as fast as possible).
"""

from typing import Any, Dict, Optional

#: The node's time modes (gear_sim's ``mode``) as the README names them.
MODE_NAMES = {'realtime': 'real time',
              'external': 'lockstep with /clock (use_sim_time)',
              'as_fast_as_possible': 'as fast as possible'}


def plural(n: int, noun: str, plural_form: Optional[str] = None) -> str:
    """'1 topic', '0 topics', '2 topics' (``plural_form`` for irregular nouns)."""
    return f'{n} {noun if n == 1 else plural_form or noun + "s"}'


def runway_phrase(source: Dict[str, Any]) -> str:
    """A runway profile's ``source`` (runway.py) as words with their article."""
    kind = source.get('kind')
    if kind == 'flat':
        return 'a flat runway'
    if kind == 'bump':
        height = source.get('height_m')
        return ('a runway with a cosine bump' if height is None else
                f'a runway with a {height * 100:g} cm cosine bump')
    if kind == 'iso8608':
        cls = source.get('class')
        return 'an ISO 8608 runway' + (f' of class {cls}' if cls else '')
    if kind == 'csv':
        return f'a measured runway ({source.get("path", "csv")})'
    if kind == 'table':
        return f'a runway table of {plural(int(source.get("points", 0)), "point")}'
    return f'a runway of kind {kind!r}'
