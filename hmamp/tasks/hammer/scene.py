"""The hammer task's objects in the arm's scene (:mod:`hmamp.sim.scene`): a nail in a wooden block.

``python -m hmamp.tasks.hammer.scene`` regenerates ``assets/hammer_scene.xml`` from these figures
and :mod:`hmamp.sim.gen3`'s; the package loads the shipped XML (:func:`load_model`).

* Wooden block 40 mm tall on the table, nail top 30 mm above the block. At the home pose the
  striking face is about 0.27 m above the nail top; a human wind-up (head 0.5 m above the
  strike point) is inside the workspace.
* Nail: a 20 g body on a vertical slide joint (``nail_depth``, m, positive = driven in, range
  0-30 mm, stiff limit), armature 1.0, friction loss 300 N with ``solreffriction 0.01``/
  ``solimpfriction 0.9999`` (without these a light body's friction barely resists), damping
  150 N*s/m; its collidable part is a 40 mm tall cylinder so a fast head cannot tunnel through.
  The block is a mocap body: each environment places its nail through ``mocap_pos``.
* The nail uses the hammer head's stiff contact (``solref 0.004 1`` / ``solimp 0.95 0.99 0.001``);
  contact bits 4 / 1: robot-nail pairs collide, nail-block pairs do not.
* Sensors: nail head, nail depth, head-nail contact (net force of head on nail, world frame);
  failure contact robot-block.
"""

from __future__ import annotations

import sys
from pathlib import Path

from hmamp.sim import scene
from hmamp.sim.scene import TABLE_Z, TaskObjects

ASSET = Path(__file__).resolve().parent / "assets" / "hammer_scene.xml"

BLOCK_HALF = (0.05, 0.05, 0.02)  # wooden block half sizes, m
NAIL_PROTRUSION = 0.030  # nail top above the block top at depth 0, m
NAIL_LENGTH = 0.040  # collidable nail cylinder, m
NAIL_RADIUS = 0.008  # m
NAIL_DEPTH_MAX = 0.030  # m
NAIL_FRICTIONLOSS = 300.0  # N
NAIL_DAMPING = 150.0  # N*s/m
NAIL_HEAD_Z = TABLE_Z + 2 * BLOCK_HALF[2] + NAIL_PROTRUSION  # nail head height at depth 0, m


# the nail's sensors, by the names the hammer env reads: its head, its depth, the head on it
NAIL_SENSORS = ('    <framepos name="nail_head" objtype="site" objname="nail_head"/>',
                '    <jointpos name="nail_depth" joint="nail_depth"/>',
                '    <contact name="head_nail" geom1="hammer_head" geom2="nail" data="found force" reduce="netforce"/>')


def nail_body(pos: str, into: str, shaft: str) -> str:
    """The nail as an MJCF body at ``pos`` in its parent: a slide joint along ``into`` (positive =
    driven in), its cylinder's attributes ``shaft`` (where it lies, from the head at the origin)."""
    return f"""      <body name="nail" pos="{pos}">
        <joint name="nail_depth" type="slide" axis="{into}" range="0 {NAIL_DEPTH_MAX}" armature="1.0" damping="{NAIL_DAMPING}"
               frictionloss="{NAIL_FRICTIONLOSS}" solreffriction="0.01 1" solimpfriction="0.9999 0.9999 0.001"
               solreflimit="0.004 1" solimplimit="0.99 0.999 0.001"/>
        <geom name="nail" type="cylinder" size="{NAIL_RADIUS} {NAIL_LENGTH / 2}" {shaft} mass="0.02"
              contype="4" conaffinity="1" solref="0.004 1" solimp="0.95 0.99 0.001" rgba="0.8 0.8 0.85 1"/>
        <site name="nail_head" pos="0 0 0" size="0.004"/>
      </body>"""


def nail_objects() -> TaskObjects:
    """The block, the nail and their sensors as MJCF fragments."""
    bx, by, bz = BLOCK_HALF
    nail_z0 = 2 * bz + NAIL_PROTRUSION  # nail top above the table at depth 0
    bodies = f"""    <body name="nail_block" mocap="true" pos="0.6 0 {TABLE_Z}">
      <geom name="block" class="env" type="box" size="{bx} {by} {bz}" pos="0 0 {bz}" material="wood"/>
{nail_body(f"0 0 {nail_z0}", "0 0 -1", f'pos="0 0 {-NAIL_LENGTH / 2}"')}
    </body>"""
    return TaskObjects(
        model_name="hmamp_hammer",
        bodies=bodies,
        sensors=NAIL_SENSORS,
        contact_sensors=('    <contact name="block_contact" subtree1="shoulder_link" body2="nail_block" data="found"/>',),
        qpos="0",
        mocap=f'mpos="0.6 0 {TABLE_Z}" mquat="1 0 0 0"',
    )


SCENE = scene.SceneFile(nail_objects, ASSET)
scene_xml, write_asset, load_model = SCENE.xml, SCENE.write, SCENE.load

if __name__ == "__main__":
    SCENE.main(sys.argv[1:])
