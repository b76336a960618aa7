"""The assembly check: rigid parts moved along their pulls run into what is still in place;
the removal order follows, or the locked parts are named."""

from __future__ import annotations

import manifold3d as m3d
import numpy as np
import pytest

from moldtools.core.steps.s13_assembly import AssemblyParams, assembly_order

X, Y = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])


def _cube(x0: float, size=(10.0, 10.0, 10.0), y0: float = 0.0):
    return m3d.Manifold.cube(size).translate((x0, y0, 0.0))


def test_parts_pulled_apart_come_off_in_any_order():
    report = assembly_order({"A": _cube(0.0), "B": _cube(10.0)}, {"A": -X, "B": X})
    assert report.passed and report.order == ["A", "B"] and report.blocking == []


def test_a_part_pulled_into_its_neighbour_waits_for_it():
    report = assembly_order({"A": _cube(0.0), "B": _cube(10.0)}, {"A": X, "B": X})
    assert report.order == ["B", "A"] and report.locked == []
    (block,) = report.blocking
    assert (block.part, block.by, block.travel_mm) == ("A", "B", 0.25)
    assert block.overlap_mm3 == pytest.approx(0.25 * 100.0, rel=1e-6)  # 0.25 mm into a 10 x 10 face


def test_two_parts_pulled_into_each_other_are_locked():
    report = assembly_order({"A": _cube(0.0), "B": _cube(10.0)}, {"A": X, "B": -X})
    assert not report.passed and report.order == [] and report.locked == ["A", "B"]
    assert len(report.warnings) == 2 and "cannot be taken off" in report.warnings[0]


def test_an_obstacle_further_along_the_pull_is_found():
    # B lies 3 mm beyond A: A moves freely for 3 mm, then runs into it
    report = assembly_order({"A": _cube(0.0), "B": _cube(13.0)}, {"A": X, "B": X})
    (block,) = report.blocking
    assert block.by == "B" and 3.0 < block.travel_mm <= 8.0 and report.order == ["B", "A"]


def test_the_core_stays_and_blocks():
    core = _cube(0.0, (10.0, 5.0, 10.0), y0=10.0)  # a plate above A
    report = assembly_order({"A": _cube(0.0)}, {"A": Y}, core=core)
    assert report.locked == ["A"] and report.blocking[0].by == "core" and "core" in report.warnings[0]
    assert assembly_order({"A": _cube(0.0)}, {"A": -Y}, core=core).order == ["A"]


def test_a_part_without_a_pull_is_locked_and_reused_pairs_give_the_same_answer():
    none = assembly_order({"A": _cube(0.0)}, {"A": None})
    assert none.locked == ["A"] and none.warnings == ["assembly: part A cannot be taken off: it has no pull direction"]
    parts, pulls = {"A": _cube(0.0), "B": _cube(10.0)}, {"A": X, "B": X}
    memo: dict = {}
    keys = {"A": b"a", "B": b"b"}
    first = assembly_order(parts, pulls, keys=keys, memo=memo)
    assert len(memo) == 2  # one entry per (part, obstacle) pair
    again = assembly_order(parts, pulls, keys=keys, memo=memo)
    assert again.order == first.order and [b.to_dict() for b in again.blocking] == [b.to_dict() for b in first.blocking]


def test_nonsense_parameters_are_refused():
    from moldtools.core.errors import InputError

    with pytest.raises(InputError):
        assembly_order({"A": _cube(0.0)}, {"A": X}, params=AssemblyParams(overlap_mm3=-1.0))
