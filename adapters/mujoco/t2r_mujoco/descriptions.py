"""The Pythonic environment abstractions pasted into prompts (root class last).

Every attribute named here exists on the run-time view (t2r_mujoco.views) with
the documented type and shape; tests/mujoco/test_consistency.py enforces it.
"""

from __future__ import annotations

__all__ = ["HOPPER", "ANT"]

HOPPER = '''\
# MuJoCo Hopper (gymnasium Hopper-v5): a planar one-legged robot (torso, thigh, leg, foot) that
# moves in the x-z plane. World frame: +x is forward, +z is up, y is always 0. Units: m, rad, s.
# Arrays are live, read-only views of the simulator state: call .copy() to keep a value across steps.
# The action passed to compute_dense_reward(self, action) is an np.ndarray of shape (3,) in [-1, 1]:
# torques on the thigh, leg and foot joints, in that order (scaled by a gear of 200).
class Joint:
    self.angle : float  # joint angle (rad); 0 = straight; see range
    self.velocity : float  # joint angular velocity (rad/s)
    self.range : np.ndarray[(2,)]  # lower and upper limit of the angle (rad)
class Torso:
    self.position : np.ndarray[(3,)]  # x, y, z of the torso centre in the world frame (m); x grows moving forward, z = 1.25 standing at reset
    self.velocity : np.ndarray[(3,)]  # linear velocity vx, vy, vz of the torso centre (m/s); vx > 0 = moving forward, vy = 0
    self.quaternion : np.ndarray[(4,)]  # orientation as a unit quaternion (w, x, y, z); a rotation about the y axis only
    self.pitch : float  # rotation about the y axis wrapped to [-pi, pi) (rad); 0 = upright, > 0 = top leaning forward (+x)
    self.pitch_unwrapped : float  # the same rotation, continuous (not wrapped), ~0 at reset: +2*pi after one full forward (front) flip, -2*pi after one backward (back) flip
    self.angular_velocity : np.ndarray[(3,)]  # angular velocity about the world x, y, z axes (rad/s); only [1], the pitch rate, is non-zero; > 0 = rotating forward
class Hopper:
    self.torso : Torso  # the torso body (top of the robot)
    self.thigh : Joint  # hip joint between torso and thigh, range [-2.62, 0]
    self.leg : Joint  # knee joint between thigh and leg, range [-2.62, 0]
    self.foot : Joint  # ankle joint between leg and foot, range [-0.79, 0.79]
    self.joint_angles : np.ndarray[(3,)]  # thigh, leg, foot angles (rad)
    self.joint_velocities : np.ndarray[(3,)]  # thigh, leg, foot angular velocities (rad/s)
    self.foot_position : np.ndarray[(3,)]  # world position of the foot centre (m); z ~ 0.06 when the foot lies flat on the ground
    self.foot_contact : bool  # True while the foot touches the ground
    self.is_healthy : bool  # gymnasium's healthy test: torso z > 0.7, |pitch| < 0.2 rad and every other state value within (-100, 100)
class Env:
    self.robot : Hopper  # the Hopper
    self.dt : float  # seconds per env step (0.008)
    self.time : float  # simulated seconds since the last reset
'''

ANT = '''\
# MuJoCo Ant (gymnasium Ant-v5): a quadruped with a spherical torso (radius 0.25 m) and four legs, each a
# hip (swings the leg horizontally) and an ankle (bends the lower leg down). Flat ground at z = 0.
# World frame: +x is forward, +y is left, +z is up. Legs are named by where they sit on the torso:
# front = +x side, back = -x side, left = +y side, right = -y side (in the torso's own frame).
# Units: m, rad, s. Arrays are live, read-only views of the simulator state: call .copy() to keep a value.
# The action passed to compute_dense_reward(self, action) is an np.ndarray of shape (8,) in [-1, 1]: torques
# (gear 150) in the order front_right hip, front_right ankle, front_left hip, front_left ankle, back_left hip,
# back_left ankle, back_right hip, back_right ankle.
class Joint:
    self.angle : float  # joint angle (rad); see range
    self.velocity : float  # joint angular velocity (rad/s)
    self.range : np.ndarray[(2,)]  # lower and upper limit of the angle (rad)
class Torso:
    self.position : np.ndarray[(3,)]  # x, y, z of the torso centre in the world frame (m); z = 0.75 at reset (it drops at once), ~0.62 standing on straightened legs, ~0.37 resting with relaxed ankles
    self.velocity : np.ndarray[(3,)]  # linear velocity in the world frame (m/s); [0] > 0 = moving forward
    self.angular_velocity : np.ndarray[(3,)]  # angular velocity in the torso's own frame (rad/s)
    self.quaternion : np.ndarray[(4,)]  # orientation quaternion (w, x, y, z), (1, 0, 0, 0) = level facing +x; unit length from the first step on (right after a reset it may be off by reset noise)
    self.rotation_matrix : np.ndarray[(3, 3)]  # orientation as a rotation matrix; its columns are the torso's forward, left and up axes in the world frame
    self.roll : float  # rotation about the forward axis (rad), > 0 = left side up
    self.pitch : float  # rotation about the left axis (rad), > 0 = front down
    self.yaw : float  # heading about the world z axis (rad), 0 = facing +x, > 0 = turned left
    self.up_z : float  # z component of the torso's up axis: 1 = level, 0 = on its side, -1 = upside down
class Leg:
    self.hip : Joint  # swings the leg about the torso's up axis, range [-0.52, 0.52]; > 0 = counter-clockwise seen from above
    self.ankle : Joint  # bends the lower leg down; |angle| in [0.52, 1.22]: a larger |angle| pushes the foot further down (raising the torso), a smaller one lifts the foot
    self.foot_position : np.ndarray[(3,)]  # world position of the foot tip (m); z ~ 0.09 on the ground
    self.foot_contact : bool  # True while this leg's lower segment touches the ground
class Ant:
    self.torso : Torso  # the torso body
    self.front_left : Leg  # leg at (+x, +y) of the torso; ankle angle in [0.52, 1.22]
    self.front_right : Leg  # leg at (+x, -y); ankle angle in [0.52, 1.22]
    self.back_left : Leg  # leg at (-x, +y); ankle angle in [-1.22, -0.52]
    self.back_right : Leg  # leg at (-x, -y); ankle angle in [-1.22, -0.52]
    self.legs : list[Leg]  # [front_left, front_right, back_left, back_right]
    self.joint_angles : np.ndarray[(8,)]  # hip and ankle angles (rad) in the order front_left, back_left, back_right, front_right (hip, ankle each)
    self.joint_velocities : np.ndarray[(8,)]  # their angular velocities (rad/s), same order
    self.is_healthy : bool  # gymnasium's healthy test: torso z in [0.2, 1.0] and the state is finite
class Env:
    self.robot : Ant  # the Ant
    self.dt : float  # seconds per env step (0.05)
    self.time : float  # simulated seconds since the last reset
'''
