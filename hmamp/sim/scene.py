"""The arm's scene as MJCF: a Kinova Gen3 holding a hammer, a table; a task adds its objects
(:class:`TaskObjects`; the hammer task's nail in a wooden block: :mod:`hmamp.tasks.hammer.scene`,
which writes and loads the compiled scene).

World frame = robot base frame (z up, the robot faces +x). Choices and their reasons:

* Links: URDF frames (rpy -> quaternions) and full inertias; one capsule per link from its
  joint to the next joint (r 0.045 m, 0.038 m at the wrist). Armature 0.1 (joints 1-4) /
  0.05 (5-7) stands for the reflected rotor inertia; joint damping 0.1 N*m*s/rad.
* Gripper: a Robotiq 2F-85 as one closed rigid body of 0.925 kg, 0.15 m long. The hammer
  (handle 0.30 m / 0.15 kg, steel head 0.45 kg) is a child body of the gripper without a joint,
  i.e. held rigidly from the start.
* Gravity compensation: every robot body has ``gravcomp="1"`` and every joint
  ``actuatorgravcomp="true"``, so the compensation is part of the motor torque and counts in the
  joint's ``actuatorfrcrange`` (39 N*m joints 1-4, 9 N*m joints 5-7).
* Motors, three actuators per joint, all clamped together by ``actuatorfrcrange``:
  ``pd_j*``: PD servo ``kp*(act - q) - kd*qd`` (forcerange = torque limit) whose set point
  ``act`` integrates ``ctrl`` (a reference velocity), so the reference moves linearly through
  each control step in C;
  ``brake_j*`` + ``governor_j*``: ``ctrl*(-c*qd) + clip(ctrl*c*qd, +-c*vmax)``, with ctrl 1 a
  damper that acts only beyond the joint speed limit, with ctrl 0 off (see :mod:`hmamp.tasks.hammer.env`).
  (Velocity gains sit in ``gainprm``: MuJoCo reads a positive ``biasprm[2]`` as a damping ratio.)
* Table top 0.20 m below the base.
* Contacts: timestep 0.002 s, implicitfast integrator, Newton solver, pyramidal cones.
  Hammer head and nail use ``solref 0.004 1`` / ``solimp 0.95 0.99 0.001`` (stiff, so an impact
  lasts milliseconds); other geoms MuJoCo's defaults. Peak force depends on these (about 2x
  between timesteps 0.002 and 0.005), so they are fixed here.
* Contact bits: robot (links, gripper, hammer) contype 1 / conaffinity 1, environment
  (floor, table, pedestal; a task's fixtures, class ``env``) 2 / 1: robot-robot and
  robot-environment pairs collide, environment-environment pairs do not.
* Sensors (read by name): keypoint positions, end-effector axes, then the task's, the arm's
  failure contacts (robot-robot, robot-world), the task's failure contacts, joint motor torques.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from hmamp.fileio import write_text
from hmamp.sim import gen3

TIMESTEP = 0.002  # s
TABLE_Z = -0.20  # table top below the robot base, m
ARMATURE = (0.1, 0.1, 0.1, 0.1, 0.05, 0.05, 0.05)  # kg*m^2
LINK_RADIUS = (0.045, 0.045, 0.045, 0.045, 0.038, 0.038, 0.038)  # capsule radius, m
BRAKE_DAMPING = (800.0, 800.0, 800.0, 800.0, 200.0, 200.0, 200.0)  # N*m*s/rad beyond vmax
HANDLE_LENGTH = 0.30
HANDLE_MASS = 0.15
HEAD_MASS = 0.45
GRASP_FROM_FLANGE = 0.13  # m along the tool axis
GRASP_FROM_BUTT = 0.06  # m along the handle
KEYPOINT_SITES = ("kp_pivot", "kp_elbow", "kp_wrist", "grasp", "handle", "mid", "head")


@dataclass(frozen=True)
class TaskObjects:
    """What a task adds to the arm's scene, as MJCF fragments (indented as the scene's)."""

    model_name: str = "hmamp_arm"
    bodies: str = ""  # worldbody elements after the robot
    sensors: tuple[str, ...] = ()  # after the arm's keypoint and end-effector sensors
    contact_sensors: tuple[str, ...] = ()  # the task's failure contacts, after the arm's own
    qpos: str = ""  # the home keyframe's values of the task's joints, after the arm's
    mocap: str = ""  # the home keyframe's mocap attributes (mpos, mquat)


ARM_ONLY = TaskObjects()


def _f(v) -> str:
    return " ".join(f"{float(x):.9g}" for x in np.atleast_1d(v))


def rpy_to_quat(rpy) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed X, Y, Z axes) -> MuJoCo quaternion (w, x, y, z)."""
    x, y, z, w = Rotation.from_euler("xyz", rpy).as_quat()
    return np.array([w, x, y, z])


def _box_inertia(mass: float, half) -> np.ndarray:
    a, b, c = (2 * np.asarray(half)) ** 2
    return mass / 12.0 * np.array([b + c, a + c, a + b])


def _hammer_xml(indent: str) -> str:
    """The hammer in its own frame: x along the handle (grasp -> head), face normal -z."""
    head_x = HANDLE_LENGTH - GRASP_FROM_BUTT - 0.0125  # head centre on the handle axis
    head_half = (0.0125, 0.0125, 0.05)
    head_centre = (head_x, 0.0, -0.01)  # head spans z in [-0.06, 0.04]: face 0.06 below the axis
    face_z = head_centre[2] - head_half[2]
    m_total = HANDLE_MASS + HEAD_MASS
    handle_c = np.array([HANDLE_LENGTH / 2 - GRASP_FROM_BUTT, 0, 0])
    com = (HANDLE_MASS * handle_c + HEAD_MASS * np.array(head_centre)) / m_total
    # inertia about the com: handle as a rod, head as a box, parallel-axis shifts
    i_handle = np.array([0.5 * HANDLE_MASS * 0.014**2, HANDLE_MASS * HANDLE_LENGTH**2 / 12, HANDLE_MASS * HANDLE_LENGTH**2 / 12])
    i_head = _box_inertia(HEAD_MASS, head_half)
    inertia = np.zeros(3)
    for mass, i_own, c in ((HANDLE_MASS, i_handle, handle_c), (HEAD_MASS, i_head, np.array(head_centre))):
        r = c - com
        inertia += i_own + mass * (np.dot(r, r) - r**2)
    lines = [
        f'<inertial pos="{_f(com)}" mass="{m_total}" diaginertia="{_f(inertia)}"/>',
        f'<geom name="handle" class="robot" type="capsule" size="0.014" fromto="{-GRASP_FROM_BUTT} 0 0 {head_x - 0.0125} 0 0" rgba="0.6 0.4 0.2 1" mass="0"/>',
        f'<geom name="hammer_head" class="robot" type="box" size="{_f(head_half)}" pos="{_f(head_centre)}" solref="0.004 1" solimp="0.95 0.99 0.001" rgba="0.5 0.5 0.55 1" mass="0"/>',
        '<site name="grasp" pos="0 0 0" size="0.008"/>',
        f'<site name="handle" pos="{head_x / 2:.6g} 0 0" size="0.008"/>',
        f'<site name="mid" pos="{head_x:.6g} 0 0" size="0.008"/>',
        f'<site name="head" pos="{head_x:.6g} 0 {face_z:.6g}" size="0.008" rgba="1 0 0 1"/>',
    ]
    return "\n".join(indent + s for s in lines)


def _hammer_quat_in_gripper() -> np.ndarray:
    """Hammer frame in the gripper frame, so that at the home pose the handle points along +x
    (away from the robot, in the swing plane) and the face points down."""
    model = _build(hammer_quat=np.array([1.0, 0, 0, 0]))
    data = mujoco.MjData(model)
    data.qpos[:7] = gen3.HOME_QPOS
    mujoco.mj_kinematics(model, data)
    r_grip = data.xmat[model.body("gripper").id].reshape(3, 3)
    r_world = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1]], float)  # hammer axes wanted in world
    r_rel = r_grip.T @ r_world
    x, y, z, w = Rotation.from_matrix(r_rel).as_quat()
    q = np.array([w, x, y, z])
    return np.round(q, 6)


def _build(hammer_quat: np.ndarray) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(scene_xml(ARM_ONLY, hammer_quat))


def scene_xml(task: TaskObjects = ARM_ONLY, hammer_quat: np.ndarray | None = None) -> str:
    """The full MJCF text of the arm's scene with ``task``'s objects. ``hammer_quat`` defaults
    to the orientation that puts the hammer face-down along +x at the home pose."""
    if hammer_quat is None:
        hammer_quat = _hammer_quat_in_gripper()
    body_lines: list[str] = []
    ind = "    "
    depth = 2
    body_lines.append(ind * depth + '<body name="base_link" childclass="robot" gravcomp="1">')
    body_lines.append(ind * (depth + 1) + f'<inertial pos="{_f(gen3.BASE_COM)}" mass="{gen3.BASE_MASS}" fullinertia="{_f(gen3.BASE_INERTIA)}"/>')
    body_lines.append(ind * (depth + 1) + f'<geom name="base_link" type="cylinder" size="0.05 {gen3.JOINTS[0].xyz[2] / 2:.6g}" pos="0 0 {gen3.JOINTS[0].xyz[2] / 2:.6g}"/>')
    depth += 1
    for i, j in enumerate(gen3.JOINTS):
        nxt = gen3.JOINTS[i + 1].xyz if i + 1 < len(gen3.JOINTS) else gen3.FLANGE_XYZ
        pad = ind * (depth + 1)
        body_lines.append(ind * depth + f'<body name="{j.child}" pos="{_f(j.xyz)}" quat="{_f(rpy_to_quat(j.rpy))}" gravcomp="1">')
        body_lines.append(pad + f'<inertial pos="{_f(j.com)}" mass="{j.mass}" fullinertia="{_f(j.inertia)}"/>')
        rng = f' range="{_f(j.limit)}"' if j.limit else ' limited="false"'
        body_lines.append(
            pad + f'<joint name="{j.name}" axis="0 0 1"{rng} armature="{ARMATURE[i]}" damping="0.1" '
            f'actuatorfrcrange="{-j.effort} {j.effort}" actuatorgravcomp="true"/>'
        )
        body_lines.append(pad + f'<geom name="{j.child}" type="capsule" size="{LINK_RADIUS[i]}" fromto="0 0 0 {_f(nxt)}"/>')
        if j.name == "joint_2":
            body_lines.append(pad + '<site name="kp_pivot" size="0.01"/>')
        elif j.name == "joint_4":
            body_lines.append(pad + '<site name="kp_elbow" size="0.01"/>')
        elif j.name == "joint_6":
            body_lines.append(pad + '<site name="kp_wrist" size="0.01"/>')
        depth += 1
    # gripper at the flange: z = tool axis
    pad = ind * (depth + 1)
    gh = (0.0425, 0.02, gen3.GRIPPER_LENGTH / 2)
    body_lines.append(ind * depth + f'<body name="gripper" pos="{_f(gen3.FLANGE_XYZ)}" quat="{_f(rpy_to_quat(gen3.FLANGE_RPY))}" gravcomp="1">')
    body_lines.append(pad + f'<inertial pos="0 0 {gh[2]:.6g}" mass="{gen3.GRIPPER_MASS}" diaginertia="{_f(_box_inertia(gen3.GRIPPER_MASS, gh))}"/>')
    body_lines.append(pad + f'<geom name="gripper" type="capsule" size="0.04" fromto="0 0 0.035 0 0 {GRASP_FROM_FLANGE - 0.02:.6g}" rgba="0.15 0.15 0.15 1"/>')
    body_lines.append(pad + '<site name="ee" pos="0 0 0" size="0.01"/>')
    body_lines.append(pad + f'<body name="hammer" pos="0 0 {GRASP_FROM_FLANGE}" quat="{_f(hammer_quat)}" gravcomp="1">')
    body_lines.append(_hammer_xml(ind * (depth + 2)))
    body_lines.append(pad + "</body>")
    body_lines.append(ind * depth + "</body>")
    for d in range(depth - 1, 1, -1):
        body_lines.append(ind * d + "</body>")
    robot = "\n".join(body_lines)

    actuators = []
    for i, j in enumerate(gen3.JOINTS):
        kp, kd = gen3.TRACKING_KP[i], gen3.TRACKING_KD[i]
        act = f' actlimited="true" actrange="{_f(j.limit)}"' if j.limit else ""
        actuators.append(
            f'    <general name="pd_{j.name}" joint="{j.name}" dyntype="integrator" gaintype="fixed" gainprm="{kp:g}" '
            f'biastype="affine" biasprm="0 {-kp:g} {-kd:g}"{act} ctrlrange="-50 50" '
            f'forcerange="{-j.effort:g} {j.effort:g}"/>'
        )
    for i, j in enumerate(gen3.JOINTS):
        c = BRAKE_DAMPING[i]
        actuators.append(f'    <general name="brake_{j.name}" joint="{j.name}" gaintype="affine" gainprm="0 0 {-c:g}" ctrlrange="0 1"/>')
    for i, j in enumerate(gen3.JOINTS):
        c, vmax = BRAKE_DAMPING[i], gen3.VELOCITY_LIMIT[i]
        actuators.append(
            f'    <general name="governor_{j.name}" joint="{j.name}" gaintype="affine" gainprm="0 0 {c:g}" ctrlrange="0 1" '
            f'forcelimited="true" forcerange="{-c * vmax:.6g} {c * vmax:.6g}"/>'
        )
    sensors = [f'    <framepos name="{s}" objtype="site" objname="{s}"/>' for s in KEYPOINT_SITES]
    sensors += [
        '    <framexaxis name="ee_x" objtype="site" objname="ee"/>',
        '    <frameyaxis name="ee_y" objtype="site" objname="ee"/>',
        *task.sensors,
        '    <contact name="self_contact" subtree1="shoulder_link" subtree2="base_link" data="found"/>',
        '    <contact name="world_contact" subtree1="shoulder_link" body2="world" data="found"/>',
        *task.contact_sensors,
    ]
    sensors += [f'    <jointactuatorfrc name="tau_{j.name}" joint="{j.name}"/>' for j in gen3.JOINTS]
    bodies = f"\n{task.bodies}" if task.bodies else ""
    qpos = f"{_f(gen3.HOME_QPOS)} {task.qpos}".strip()
    mocap = f" {task.mocap}" if task.mocap else ""
    return f"""<mujoco model="{task.model_name}">
  <!-- generated by hmamp/sim/scene.py from Kinova's GEN3_URDF_V12 figures; do not edit -->
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{TIMESTEP}" integrator="implicitfast" solver="Newton" cone="pyramidal" gravity="0 0 -9.81"/>
  <size memory="2M"/>
  <visual><global offwidth="1280" offheight="720"/><quality shadowsize="2048"/></visual>
  <default>
    <default class="robot">
      <geom contype="1" conaffinity="1" rgba="0.75 0.75 0.78 1" group="1"/>
      <site group="3" rgba="0 0.6 1 1"/>
    </default>
    <default class="env">
      <geom contype="2" conaffinity="1" group="0"/>
    </default>
  </default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.3 0.35 0.4" rgb2="0.25 0.3 0.35" width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
    <material name="wood" rgba="0.55 0.38 0.22 1"/>
    <material name="table" rgba="0.72 0.62 0.5 1"/>
  </asset>
  <worldbody>
    <light pos="0.5 -1 2" dir="-0.3 0.5 -1" directional="true"/>
    <light pos="0.3 0.5 1.5" dir="0 -0.3 -1"/>
    <camera name="side" pos="0.4 -2.2 0.4" xyaxes="1 0 0 0 0.12 1"/>
    <geom name="floor" class="env" type="plane" size="3 3 0.1" pos="0 0 -0.75" material="grid"/>
    <geom name="pedestal" class="env" type="cylinder" size="0.08 {(0.75 - 0.001) / 2:.6g}" pos="0 0 {-(0.75 + 0.001) / 2:.6g}" rgba="0.3 0.3 0.3 1"/>
    <geom name="table" class="env" type="box" size="0.45 0.6 0.02" pos="0.65 0 {TABLE_Z - 0.02}" material="table"/>
{robot}{bodies}
  </worldbody>
  <contact>
    <!-- the base is welded to the world, so MuJoCo's parent-child filter does not apply -->
    <exclude body1="base_link" body2="shoulder_link"/>
  </contact>
  <actuator>
{chr(10).join(actuators)}
  </actuator>
  <sensor>
{chr(10).join(sensors)}
  </sensor>
  <keyframe>
    <key name="home" qpos="{qpos}" act="{_f(gen3.HOME_QPOS)}"{mocap}/>
  </keyframe>
</mujoco>
"""


def load_model(path: str | Path) -> mujoco.MjModel:
    """Compile a scene file (a task's, :func:`hmamp.tasks.hammer.scene.load_model`)."""
    return mujoco.MjModel.from_xml_path(str(path))


@dataclass(frozen=True)
class SceneFile:
    """A task's compiled scene: the MJCF its objects make (:meth:`xml`), the shipped file
    (``asset``) that the package loads, and the command that rewrites it (:meth:`main`)."""

    objects: object  # () -> TaskObjects
    asset: Path

    def xml(self) -> str:
        return scene_xml(self.objects())

    def write(self, path: Path | None = None) -> Path:
        write_text(path or self.asset, self.xml())
        return path or self.asset

    def load(self, path: Path | None = None) -> mujoco.MjModel:
        """Compile the shipped scene (or an MJCF file with the same names)."""
        return load_model(path or self.asset)

    def main(self, argv: list[str]) -> None:
        """``python -m <the task's scene module> [PATH]``: write the scene (default: the shipped file)."""
        print(self.write(Path(argv[0]) if argv else None))
