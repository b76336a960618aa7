"""Extra cuts of parts that fail demolding (moldtools.core.steps.s10_refine.refine_parts) on the blind tube.

The capsule-in-a-box case (test_parts_geometry) split 45 deg below the equator: part A wraps
the tube 8 deg beyond what Eq. 1 allows (36.87 deg at r = 4 mm), so no direction pulls it
off. The refinement must cut it through where it fails into halves that both come off,
keep every bit of mold material, and leave B (which comes off along -y) alone.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from moldtools.core.steps.s11_checks import LumenDistance
from moldtools.core.design import DesignParams
from moldtools.core.steps.s10_refine import refine_parts
from moldtools.core.steps.s02_main_plane import MainFrame
from moldtools.core.geometry.tree import Branch, CenterlineTree
from test_parts_geometry import HALF_LENGTH, R_LUMEN, capsule_case, wrap_split


def test_a_part_wrapping_beyond_eq1_is_cut_through_its_failure_and_both_halves_come_off():
    case = capsule_case(wrap_split(45.0))
    axis = np.array([[0.0, 0.0, -HALF_LENGTH], [0.0, 0.0, HALF_LENGTH]])
    tree = CenterlineTree([Branch(0, -1, 0, axis, radius_mm=R_LUMEN)], axis[1])
    frame = MainFrame(np.zeros(3), [0.0, 1.0, 0.0], np.eye(3), np.eye(3))
    refined = refine_parts(case.parts, SimpleNamespace(gross=case.gross), frame, tree,
                                    LumenDistance(case.lumen), DesignParams())
    assert [r.splits for r in refined.records] == ["A"] and refined.records[0].source == "refinement"
    assert sorted(refined.parts) == ["A1", "A2", "B"]
    # the cut passes through A's failure: the lip where the wrap ends (y = y0, |x| = 4.24)
    rec = refined.records[0]
    failed = np.array([float(v) for v in rec.reason.split("(")[1].rstrip(")").split(",")])
    assert abs(failed[1] - wrap_split(45.0)) < 0.3
    assert abs((failed - rec.origin) @ rec.normal) < 0.01  # reason rounds to 0.01 mm
    for name, mesh in refined.parts.items():
        assert mesh.is_watertight() and len(mesh.to_manifold().decompose()) == 1
        assert refined.pulls[name].direction is not None, name
        assert refined.demolds[name].passed, refined.demolds[name].message
        assert refined.demolds[name].min_clearance_mm >= 0.75
        assert mesh.volume() >= DesignParams().min_extra_part_mm3
    assert np.allclose(refined.pulls["B"].direction, [0.0, -1.0, 0.0], atol=1e-3)
    before = sum(m.volume() for m in case.parts.values())
    assert abs(sum(m.volume() for m in refined.parts.values()) - before) < 1e-6 * before
