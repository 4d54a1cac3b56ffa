"""Fields to fit or design, from ``--vary`` options.

A ``--vary`` option names a numeric field of the design by its field path
(:mod:`softrigid.io.variables`), optionally with a range or a list of values::

    --vary joints.medium.rest_strain[2]=-20:20        a range (the field's units)
    --vary materials.tpu_302.youngs_modulus           the default range: a factor 3 either side
                                                      of the design's value (log scale)
    --vary fingers[*].tendon_offset=0.004:0.007:linear   a range and its scale (log or linear)
    --vary materials.tpu_302.infill                   the catalogue's whole range
    --vary links.phalanx.length=0.02,0.025,0.03       a list of values (``design`` only)

A range whose low end is positive is searched on a log scale unless ``:linear`` is given; an
infill setting linearly. Every value is checked by the design's own rules
(:meth:`~softrigid.io.variables.DesignDocument.check`): a bad path, or an end of a range the
design refuses, is an error naming the field.
"""

from __future__ import annotations

import re
from typing import Mapping, Sequence

import numpy as np

from ..design.fields import FieldSpace, FreeField
from ..errors import DesignError
from .variables import DesignDocument, Variable, parse_field

__all__ = ["DEFAULT_FACTOR", "parse_vary", "field_space", "field_start"]

DEFAULT_FACTOR = 3.0
"""A ``--vary FIELD`` without a range spans this factor either side of the design's value."""

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


def field_start(doc: DesignDocument, name: str) -> float:
    """The design's value of a field: the mean of its entries when it names several (``[*]`` or a
    list field; fitting it sets them all to one value)."""
    values = np.concatenate([np.ravel(np.asarray(v, dtype=float)) for v in doc.get(name)])
    return float(values.mean())


def parse_vary(doc: DesignDocument, option: str, factor: float = DEFAULT_FACTOR) -> Variable:
    """A :class:`~softrigid.io.variables.Variable` of a ``--vary`` option, its range filled in
    from the design when not given, checked against the design (errors name the field)."""
    name, _, spec = option.partition("=")
    name = name.strip()
    parse_field(name)
    infill = parse_field(name)[-1] == "infill" and parse_field(name)[0] == "materials"
    spec = spec.strip()
    if spec and "," in spec:
        try:
            values = tuple(float(v) for v in spec.split(","))
        except ValueError:
            raise DesignError(name, f"a list of values must be numbers separated by commas, got {spec!r}") from None
        var = Variable(name, values=values)
    elif spec:
        parts = spec.split(":")
        scale = parts.pop() if len(parts) == 3 else None
        if len(parts) != 2 or not all(re.fullmatch(_NUMBER, p.strip()) for p in parts):
            raise DesignError(name, f"a range is LOW:HIGH or LOW:HIGH:log|linear (e.g. {name}=0.004:0.007), "
                                    f"got {spec!r}")
        low, high = (float(p) for p in parts)
        var = Variable(name, low, high, scale=scale or ("log" if low > 0 and not infill else "linear"))
    else:
        if infill:
            setting = doc.catalogue.setting
            var = Variable(name, float(setting[0]), float(setting[-1]))
        else:
            start = field_start(doc, name)
            if not start > 0:
                raise DesignError(name, f"its value {start:g} gives no default range: give one, "
                                        f"{name}=LOW:HIGH")
            var = Variable(name, start / factor, start * factor, scale="log")
    try:
        doc.check([var])
    except DesignError as err:
        if not spec:
            raise DesignError(name, f"{err.reason}; the default range (a factor {factor:g} either side) is "
                                    f"too wide here: give one, {name}=LOW:HIGH") from None
        raise
    return var


def field_space(doc: DesignDocument, variables: Sequence[Variable], levels: bool = False) -> FieldSpace:
    """The fields of ``variables``, started at the design's values (clipped into their ranges), on
    the gripper ``doc`` builds. A list of values is searched over its span and kept as the field's
    ``levels`` (to round to) when ``levels`` is true, else refused (a calibration fits a
    continuous value)."""
    fields = []
    for v in variables:
        if v.values is not None and not levels:
            raise DesignError(v.field, "a calibration fits a continuous value: give a range LOW:HIGH, "
                                       "not a list of values")
        low, high = (v.low, v.high) if v.values is None else (min(v.values), max(v.values))
        if not low < high:
            raise DesignError(v.field, f"needs at least two different values, got {list(v.values)}")
        start = min(max(field_start(doc, v.field), low), high)
        fields.append(FreeField(v.field, start, low, high, log=v.scale == "log", levels=v.values))

    def build(values: Mapping[str, float]):
        return doc.assign(values).gripper()

    return FieldSpace(tuple(fields), build)
