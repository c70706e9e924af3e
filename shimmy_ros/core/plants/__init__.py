"""Gear models as a family: the registry of plants (see :mod:`.base` for the interface).

``get(name)`` returns the plant; ``names()`` lists them; :func:`load_file` reads a gear YAML
whose optional ``model:`` key names the plant (default :data:`DEFAULT_PLANT`). The only place
that maps a model name to code.
"""

from pathlib import Path
from typing import Any, Dict, Optional, Tuple

from shimmy_ros.core.errors import brief, capped, ParameterError
from shimmy_ros.core.plants.base import Parameter, Plant, PlantGear, Quantity
from shimmy_ros.core.plants.dsj2023 import Dsj2023
from shimmy_ros.core.plants.somieski1997 import Somieski1997
from shimmy_ros.core.plants.thota2009 import Thota2009
from shimmy_ros.core.plants.thota_hopfdata import ThotaHopfdata
from shimmy_ros.core.plants.towed_wheel import TowedWheel

__all__ = ['DEFAULT_PLANT', 'from_recorded', 'get', 'load_file', 'load_gear', 'names',
           'Parameter', 'Plant', 'plant_of', 'Quantity']

#: The plant of a gear file without a ``model:`` key.
DEFAULT_PLANT = 'dsj2023'
#: The key of a gear file naming its plant.
MODEL_KEY = 'model'

_PLANTS: Dict[str, Plant] = {p.name: p for p in (Dsj2023(), Thota2009(), Somieski1997(),
                                                 TowedWheel(), ThotaHopfdata())}


def names():
    """The registered plant names."""
    return list(_PLANTS)


def get(name: str) -> Plant:
    """The plant of that name; ParameterError listing the known ones otherwise."""
    try:
        return _PLANTS[name]
    except (KeyError, TypeError):
        raise ParameterError(f'unknown model {brief(name)} (known: {", ".join(_PLANTS)})') \
            from None


def load_file(path: Optional[Path], model: Optional[str] = None) -> Tuple[Plant, Dict[str, Any]]:
    """(plant, validated values) of a gear file; ``None``: the plant's shipped values.

    A dsj2023 file goes through :func:`shimmy_ros.core.physics.parameters.load_parameters`
    (every check of the 5-DOF loader); others are a flat mapping of the plant's parameters.
    ``model`` (a command line's ``--model``) must agree with the file's ``model:`` key.
    """
    if path is None:
        plant = get(model or DEFAULT_PLANT)
        return plant, plant.defaults()
    from shimmy_ros.core.formats.text import read_text
    from shimmy_ros.core.physics import parameters as gear
    text = read_text(Path(path), gear.MAX_PARAMETER_FILE_BYTES, 'gear parameter file',
                     ParameterError)
    from shimmy_ros.core.formats.yaml_strict import load_strict_yaml
    data = load_strict_yaml(text, capped(str(path), 200), ParameterError, max_depth=4)
    data = {} if data is None else data
    if not isinstance(data, dict):
        raise ParameterError(f'{path}: expected a mapping of gear parameters')
    named = data.pop(MODEL_KEY, None)
    if named is not None and model is not None and named != model:
        raise ParameterError(f'{path}: the file is for model {brief(named)}, not {model!r}')
    plant = get(named or model or DEFAULT_PLANT)
    return plant, plant.read_values(Path(path), data)


def load_gear(path: Optional[Path], overrides=(), model: Optional[str] = None):
    """(plant, gear) of a gear file with command-line overrides: what a run takes.

    The gear is the plant's own (:meth:`Plant.gear`): the default plant's
    :class:`~shimmy_ros.core.physics.parameters.GearParameters`, or a
    :class:`~shimmy_ros.core.plants.base.PlantGear`.
    """
    plant, values = load_file(path, model)
    return plant, plant.override(plant.gear(values), overrides)


def from_recorded(values: Any, where: str):
    """(plant, gear) of a run file's ``gear_parameters`` (``model`` key: the plant)."""
    if not isinstance(values, dict):
        raise ParameterError(f'{where}: gear_parameters must be a mapping')
    values = dict(values)
    plant = get(values.pop(MODEL_KEY, DEFAULT_PLANT))
    return plant, plant.from_recorded(values, where)


def plant_of(gear: Any) -> Plant:
    """The plant of a gear (a PlantGear names it; GearParameters are the default plant's)."""
    return gear.plant if isinstance(gear, PlantGear) else get(DEFAULT_PLANT)
