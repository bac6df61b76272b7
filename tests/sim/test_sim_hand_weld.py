"""The acquisition weld holds the object at its centre, in every scene (sim/models.py
``add_object``, which the loaded hands use too): a force through the centre of the
welded ball moves it on the weld's soft constraint without turning it, wherever the
ball is; anchored at the world origin the weld lets the same force swing the ball about
the origin (150 mm above it: 105 mm and 41° in 0.2 s, against 0.47 mm and no turn)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from sim.models import ContactSettings, add_object, new_root


def _held_ball(position, anchor=None):
    """(translation m, rotation rad) of a welded 0.1 kg ball after 0.2 s under 1 N along x
    through its centre."""
    settings = ContactSettings()
    root = new_root("weld", settings)
    _, weld = add_object(root, "sphere", (0.025,), 0.1, position, settings)
    if anchor is not None:
        root.find("equality", weld).anchor = anchor
    model = mujoco.MjModel.from_xml_string(root.to_xml_string())
    data = mujoco.MjData(model)
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "object")
    mujoco.mj_forward(model, data)
    start = data.xpos[body].copy()
    for _ in range(200):
        data.xfrc_applied[body, :3] = (1.0, 0.0, 0.0)
        mujoco.mj_step(model, data)
    quat = data.xquat[body]
    angle = 2.0 * np.arctan2(np.linalg.norm(quat[1:]), abs(quat[0]))
    return float(np.linalg.norm(data.xpos[body] - start)), float(angle)


@pytest.mark.parametrize("position", [(0.0, 0.0, 0.15), (0.3, -0.2, 1.0)])
def test_a_force_through_the_centre_moves_the_welded_ball_without_turning_it(position):
    moved, turned = _held_ball(position)
    assert moved > 1e-5  # the weld is soft: the force does move the ball ...
    assert turned < 1e-9  # ... but gives no moment about the weld point
    # At the world origin the weld point's lever turns the ball under the same force.
    _, turned_at_origin = _held_ball(position, anchor=(0.0, 0.0, 0.0))
    assert turned_at_origin > 1e3 * max(turned, 1e-12)
