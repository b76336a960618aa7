"""DesignParams as document-object properties (moldtools.fc.step_params; no FreeCAD needed)."""

from __future__ import annotations

from dataclasses import fields, is_dataclass

import pytest

from moldtools.core.design_params import DesignParams
from moldtools.core.errors import InputError
from moldtools.core.pipeline import STEP_NAMES
from moldtools.fc.step_params import build_params, param_fields, split_kwargs


def _leaves(record, prefix=()):
    for f in fields(record):
        value = getattr(record, f.name)
        if is_dataclass(value):
            yield from _leaves(value, prefix + (f.name,))
        elif value is None or isinstance(value, (bool, int, float, str)):
            yield prefix + (f.name,)


def test_every_number_is_a_property_owned_by_a_step():
    by_path = {p.path: p for p in param_fields()}
    assert set(by_path) == set(_leaves(DesignParams()))
    assert len({p.prop for p in by_path.values()}) == len(by_path)  # property names unique
    for p in by_path.values():
        assert p.owner in STEP_NAMES, p
    assert by_path[("wall", "wall_mm")].type == "App::PropertyLength"
    assert by_path[("wall", "wall_mm")].owner == "tbt"  # before every step that reads the wall
    assert by_path[("criticality", "fixed_theta_min_deg")].type == "App::PropertyAngle"
    assert by_path[("criticality", "fixed_theta_min_deg")].optional  # None: Eq. 1 per branch


def test_keyword_parameters():
    values = split_kwargs({"wall_mm": 2.5, "tbt_loft_mm": 4.0, "fixed_theta_min_deg": 106.0})
    params = build_params(values)
    assert params.wall.wall_mm == 2.5 and params.tbt.loft_mm == 4.0
    assert params.criticality.fixed_theta_min_deg == 106.0
    assert params.body == DesignParams().body  # the rest default


def test_unknown_keyword_names_the_known_ones():
    with pytest.raises(InputError) as err:
        split_kwargs({"wal_mm": 2.0})
    assert "wal_mm" in err.value.message() and "wall_mm" in err.value.message()
