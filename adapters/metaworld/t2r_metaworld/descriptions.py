"""The environment abstraction of each task: the Pythonic class text pasted into the prompt.

Each task's description names only that task's objects. The root class
(``Env``, the run-time ``self`` of reward code) comes last. Every attribute
here exists on the view (:mod:`t2r_metaworld.view`) with this type and shape;
``tests/metaworld/test_consistency.py`` checks it for every task.

Conventions: world frame, metres; x to the robot's right, y away from the
robot base across the table, z up. Quaternions are (w, x, y, z).
"""

from __future__ import annotations

from t2r_metaworld.tasks import MetaWorldTask, task_info

__all__ = ["describe", "ROBOT_CLASS", "OBJECT_CLASSES"]

ROBOT_CLASS = """\
class Robot:
    self.ee_position : np.ndarray[(3,)]  # tool centre point (TCP): midpoint between the two fingertips, world frame (m)
    self.prev_ee_position : np.ndarray[(3,)]  # ee_position before the last env step (equal to ee_position right after reset)
    self.init_ee_position : np.ndarray[(3,)]  # ee_position at the start of the episode
    self.hand_position : np.ndarray[(3,)]  # the hand (wrist) body, about 0.045 m above the TCP (m)
    self.gripper_openness : float  # distance between the fingers, normalised to [0, 1]: 0 = closed, 1 = fully open
    self.left_finger_position : np.ndarray[(3,)]  # tip of the left finger (m)
    self.right_finger_position : np.ndarray[(3,)]  # tip of the right finger (m)
"""

OBJECT_CLASSES: dict[str, tuple[str, str]] = {
    # kind -> (class text, attribute name on the root)
    "drawer": (
        """\
class Drawer:
    self.handle_position : np.ndarray[(3,)]  # the point on the drawer handle that the task measures (m)
    self.prev_handle_position : np.ndarray[(3,)]  # handle_position before the last env step
    self.init_handle_position : np.ndarray[(3,)]  # handle_position at the start of the episode
    self.position : np.ndarray[(3,)]  # centre of mass of the sliding drawer box (m)
    self.quaternion : np.ndarray[(4,)]  # orientation of the drawer box (w, x, y, z); it only slides, so this stays constant
    self.opening : float  # how far the drawer is pulled out towards the robot, along -y (m): 0 = closed, about 0.16 = fully open
""",
        "drawer",
    ),
    "window": (
        """\
class Window:
    self.handle_position : np.ndarray[(3,)]  # the point on the window handle that the task measures (m)
    self.prev_handle_position : np.ndarray[(3,)]  # handle_position before the last env step
    self.init_handle_position : np.ndarray[(3,)]  # handle_position at the start of the episode
    self.position : np.ndarray[(3,)]  # centre of the sliding window pane (m)
    self.quaternion : np.ndarray[(4,)]  # orientation of the window pane (w, x, y, z); it only slides, so this stays constant
    self.slide : float  # how far the pane has slid along +x (m): 0 = closed, 0.2 = fully open
""",
        "window",
    ),
    "button": (
        """\
class Button:
    self.position : np.ndarray[(3,)]  # centre of the button's front face, the part the gripper pushes (m)
    self.prev_position : np.ndarray[(3,)]  # position before the last env step
    self.init_position : np.ndarray[(3,)]  # position at the start of the episode
    self.quaternion : np.ndarray[(4,)]  # orientation of the button (w, x, y, z)
    self.depth : float  # how far the button is pushed in along +y (m): 0 = released
""",
        "button",
    ),
    "puck": (
        """\
class Puck:
    self.position : np.ndarray[(3,)]  # centre of the puck, about 4 cm across (m); resting on the table its z is about 0.07
    self.prev_position : np.ndarray[(3,)]  # position before the last env step
    self.init_position : np.ndarray[(3,)]  # position at the start of the episode
    self.quaternion : np.ndarray[(4,)]  # orientation of the puck (w, x, y, z)
""",
        "puck",
    ),
    "lock": (
        """\
class Lock:
    self.position : np.ndarray[(3,)]  # a point at the tip of the lock's lever, the part the gripper pushes (m)
    self.prev_position : np.ndarray[(3,)]  # position before the last env step
    self.init_position : np.ndarray[(3,)]  # position at the start of the episode
    self.quaternion : np.ndarray[(4,)]  # orientation of the lock lever (w, x, y, z)
    self.angle : float  # rotation of the lever (rad): about 1.57 when locked, decreasing as it turns open (about 0.25 at success)
""",
        "lock",
    ),
    "door": (
        """\
class Door:
    self.handle_position : np.ndarray[(3,)]  # centre of the door handle (m)
    self.prev_handle_position : np.ndarray[(3,)]  # handle_position before the last env step
    self.init_handle_position : np.ndarray[(3,)]  # handle_position at the start of the episode
    self.handle_quaternion : np.ndarray[(4,)]  # orientation of the handle (w, x, y, z)
    self.position : np.ndarray[(3,)]  # origin of the door leaf, on its hinge axis (m)
    self.quaternion : np.ndarray[(4,)]  # orientation of the door leaf (w, x, y, z)
    self.angle : float  # hinge angle (rad): about -1.57 wide open, 0 = closed
""",
        "door",
    ),
    "handle": (
        """\
class Handle:
    self.position : np.ndarray[(3,)]  # the end of the handle, the part that is pressed down (m)
    self.prev_position : np.ndarray[(3,)]  # position before the last env step
    self.init_position : np.ndarray[(3,)]  # position at the start of the episode
    self.quaternion : np.ndarray[(4,)]  # orientation of the handle (w, x, y, z)
    self.depth : float  # how far the handle has been pressed down (m): 0 = up
""",
        "handle",
    ),
}

# What the goal is, per task (the comment of Env.goal_position).
GOAL_COMMENTS: dict[str, str] = {
    "drawer-open": "where the handle must go (drawer fully open); success when ||drawer.handle_position - goal_position|| <= 0.03",
    "drawer-close": "where the handle must go (drawer closed); success when ||drawer.handle_position - goal_position|| <= 0.065",
    "window-open": "a point on the open position's line (only its x matters); success when |window.handle_position[0] - goal_position[0]| <= 0.05",
    "window-close": "a point on the closed position's line (only its x matters); success when |window.handle_position[0] - goal_position[0]| <= 0.05",
    "button-press": "the pressed-in position of the button face (only its y matters); success when |button.position[1] - goal_position[1]| <= 0.02",
    "sweep-into": "the hole in the table; success when the puck is within 0.05 m of it in x-y: ||puck.position[:2] - goal_position[:2]|| <= 0.05",
    "door-unlock": "where the lever tip is when unlocked (only its x matters); success when |lock.position[0] - goal_position[0]| <= 0.02",
    "door-close": "where the handle is when the door is closed; success when ||door.handle_position - goal_position|| <= 0.08",
    "handle-press": "the pressed-down handle position (only its z matters); success when |handle.position[2] - goal_position[2]| <= 0.05",
    "handle-press-side": "the pressed-down handle position (only its z matters); success when |handle.position[2] - goal_position[2]| <= 0.05",
}

OBJECT_COMMENTS: dict[str, str] = {
    "drawer": "the drawer, whose handle faces the robot",
    "window": "the sliding window, with its handle facing the robot",
    "button": "the button, mounted on a box and pushed along +y",
    "puck": "the puck to sweep into the hole",
    "lock": "the lock on the door, a lever turned by pushing it",
    "door": "the door, hinged on a vertical axis",
    "handle": "the handle, pressed down about its pivot",
}


def describe_info(t: MetaWorldTask) -> str:
    """The description of one task."""
    obj_class, attr = OBJECT_CLASSES[t.obj]
    cls_name = obj_class.split()[1].rstrip(":")
    root = (
        "class Env:\n"
        "    self.robot : Robot  # the Sawyer arm and its gripper\n"
        f"    self.{attr} : {cls_name}  # {OBJECT_COMMENTS[t.obj]}\n"
        f"    self.goal_position : np.ndarray[(3,)]  # {GOAL_COMMENTS[t.name]}\n"
        "    self.dt : float  # seconds per env step (0.0125)\n"
    )
    return ROBOT_CLASS + obj_class + root


def describe(task) -> str:
    """The description of ``task`` (a TaskSpec or task id)."""
    return describe_info(task_info(task))
