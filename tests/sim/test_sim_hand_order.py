"""A loaded hand behaves the same whatever the order of its elements in the file
(docs/hands.md, "The hand spec"): the Allegro-like hand written with its fingers' bodies
and its actuators in reverse order (so every qpos, dof, geom and actuator index moves)
places, approaches, acquires and runs as the original; and a spec whose per-preset
object positions miss the asked grasp is refused instead of placing the ball elsewhere."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from sim.config import ExperimentConfig
from sim.hands.allegro import write_allegro_like
from sim.hands.approach import Approach
from sim.hands.defaults import FEEDBACK_GAIN, K_NORMAL
from sim.hands.loader import load_hand
from sim.hands.scenario import build_hand_scenario, run_hand
from sim.hands.spec import parse_spec
from sim.models import ContactSettings


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """(original MJCF, reversed MJCF, spec) of the Allegro-like hand."""
    xml, spec = write_allegro_like(tmp_path_factory.mktemp("allegro"))
    tree = ET.parse(xml)
    palm, actuators = tree.find("worldbody/body"), tree.find("actuator")
    assert palm is not None and actuators is not None
    for parent, tag in ((palm, "body"), (actuators, None)):
        children = [c for c in parent if tag is None or c.tag == tag]
        for child in children:
            parent.remove(child)
        parent.extend(reversed(children))
    reversed_xml = xml.with_name("reversed.xml")
    tree.write(reversed_xml)
    return xml, reversed_xml, spec


#: MuJoCo's noslip iterations converged (to its 1e-12 tolerance): the default 10 leave the
#: result depending on the order of the contact constraints, by up to 0.4 mrad and 5 mN on
#: the four-finger grasp on the weld (three contacts and more with the weld: statically
#: indeterminate); converged, the two files agree to 1e-7.
_CONVERGED = ContactSettings(pad_condim=3, noslip_iterations=100)


def _run(spec, xml, grasp, law):
    """The hand loaded from ``xml`` and a 0.3 s task after a 0.2 s approach, its log."""
    hand = load_hand(spec, xml, grasp=grasp, approach=Approach(0.015, 0.2), settings=_CONVERGED)
    config = ExperimentConfig.three_finger(
        duration=0.3,
        law=law,
        lam=1.0 if law == "coordinated" else 0.0,
        k_normal=K_NORMAL,
        feedback_gain=FEEDBACK_GAIN,
    )
    return hand, run_hand(build_hand_scenario(hand, config))


@pytest.mark.slow
@pytest.mark.parametrize("grasp, law", [("four", "individual"), ("tripod-poor", "coordinated")])
def test_the_order_of_bodies_and_actuators_does_not_change_the_run(files, grasp, law):
    xml, reversed_xml, spec = files
    (a, log_a), (b, log_b) = _run(spec, xml, grasp, law), _run(spec, reversed_xml, grasp, law)
    # The file order did change MuJoCo's indices ...
    pa, pb = a.physics(), b.physics()
    assert list(pa.named.data.qpos.axes.row.names) != list(pb.named.data.qpos.axes.row.names)
    assert list(pa.named.data.ctrl.axes.row.names) != list(pb.named.data.ctrl.axes.row.names)
    # ... but not the placement (per joint name: the IK runs on the same kinematics) ...
    for table in ("initial_qpos", "initial_ctrl", "preshape"):
        ta, tb = getattr(a, table), getattr(b, table)
        assert ta.keys() == tb.keys()
        np.testing.assert_allclose([tb[k] for k in ta], list(ta.values()), atol=1e-10)
    # ... nor the run (measured ≤ 1e-7 rad, m, N; against 13 mrad of α_f for a ball
    # placed 18 mm away).
    assert not log_a.dropped and not log_b.dropped and len(log_a.ticks) == len(log_b.ticks)
    for k in (0, len(log_a.ticks) - 1):
        ta, tb = log_a.ticks[k], log_b.ticks[k]
        for ca, cb in zip(ta.command.contacts, tb.command.contacts):
            np.testing.assert_allclose(cb.alpha_f, ca.alpha_f, atol=1e-6)
            np.testing.assert_allclose(cb.alpha_o, ca.alpha_o, atol=1e-6)
        np.testing.assert_allclose(tb.truth.g_po, ta.truth.g_po, atol=1e-6)
        for fa, fb in zip(ta.truth.fingers, tb.truth.fingers):
            np.testing.assert_allclose(fb.contact.force, fa.contact.force, atol=1e-6)
            np.testing.assert_allclose(fb.theta, fa.theta, atol=1e-6)


def test_a_per_preset_table_without_the_grasp_is_refused():
    finger = {"name": "f", "joints": ["a"], "tip": "t"}
    spec = parse_spec({"object_position": {"tripod": [0.0, 0.0, 0.1]}, "finger": [finger]})
    assert spec.position_for("tripod") == (0.0, 0.0, 0.1)
    with pytest.raises(ValueError, match=r"object_position\.tripod-poor: .* has tripod"):
        spec.position_for("tripod-poor")
    common = parse_spec({"object_position": [0.0, 0.0, 0.2], "finger": [finger]})
    assert common.position_for("four") == (0.0, 0.0, 0.2)
    assert parse_spec({"finger": [finger]}).position_for("four") is None


def test_the_example_spec_places_every_preset():
    """The shipped Wonik Allegro spec gives every preset its ball position, the
    Allegro-like hand's (the same hand compiled: docs/hands.md)."""
    from pathlib import Path

    from sim.hands.allegro import OBJECT_POSITIONS
    from sim.hands.defaults import GRASPS
    from sim.hands.spec import read_spec

    spec = read_spec(Path(__file__).parents[2] / "examples/hands/wonik_allegro_right.toml")
    for grasp in GRASPS:
        assert spec.position_for(grasp) == OBJECT_POSITIONS[grasp]
