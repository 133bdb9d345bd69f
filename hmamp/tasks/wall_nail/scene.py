"""The wall-nail task's objects in the arm's scene (:mod:`hmamp.sim.scene`): a vertical board
standing on the table in front of the arm, and a nail in it pointing back at the arm.

``python -m hmamp.tasks.wall_nail.scene`` regenerates ``assets/wall_nail_scene.xml``; the package
loads the shipped XML (:func:`load_model`).

* Board: a fixed 40 mm thick box whose face (toward the arm) is the plane x = ``BOARD_X``,
  0.8 m wide, from the table top to 0.8 m above it.
* Nail: the hammer task's nail (mass, armature, friction loss, damping, stiff limit, contact),
  turned to lie along x: a slide joint ``nail_depth`` along +x (positive = driven in, 0-30 mm),
  its head ``NAIL_PROTRUSION`` in front of the face. It hangs from a mocap body (``nail_mount``,
  on the face) that each env places; the board itself does not move.
* Sensors: as the hammer task's (``nail_head``, ``nail_depth``, ``head_nail``) and the failure
  contact ``board_contact`` (any part of the arm or the hammer on the board).
"""

from __future__ import annotations

import sys
from pathlib import Path

from hmamp.sim import scene
from hmamp.sim.scene import TABLE_Z, TaskObjects
from hmamp.tasks.hammer.scene import NAIL_LENGTH, NAIL_PROTRUSION, NAIL_SENSORS, nail_body

ASSET = Path(__file__).resolve().parent / "assets" / "wall_nail_scene.xml"

BOARD_X = 0.85  # m: the board's face, in front of the base
BOARD_HALF = (0.02, 0.4, 0.4)  # m: half thickness, width, height
NAIL_HEAD_X = BOARD_X - NAIL_PROTRUSION  # m: the nail head at depth 0


def wall_objects() -> TaskObjects:
    """The board, the nail's mount and the nail, and their sensors, as MJCF fragments."""
    bx, by, bz = BOARD_HALF
    bodies = f"""    <body name="board" pos="{BOARD_X + bx} 0 {TABLE_Z + bz}">
      <geom name="board" class="env" type="box" size="{bx} {by} {bz}" material="wood"/>
    </body>
    <body name="nail_mount" mocap="true" pos="{BOARD_X} 0 0.25">
{nail_body(f"{-NAIL_PROTRUSION} 0 0", "1 0 0", f'pos="{NAIL_LENGTH / 2} 0 0" zaxis="1 0 0"')}
    </body>"""
    return TaskObjects(
        model_name="hmamp_wall_nail",
        bodies=bodies,
        sensors=NAIL_SENSORS,
        contact_sensors=('    <contact name="board_contact" subtree1="shoulder_link" body2="board" data="found"/>',),
        qpos="0",
        mocap=f'mpos="{BOARD_X} 0 0.25" mquat="1 0 0 0"',
    )


SCENE = scene.SceneFile(wall_objects, ASSET)
scene_xml, write_asset, load_model = SCENE.xml, SCENE.write, SCENE.load

if __name__ == "__main__":
    SCENE.main(sys.argv[1:])
