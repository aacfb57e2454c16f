import math

import numpy as np


def compute_dense_reward(self, action) -> float:
    robot = self.robot
    torso = robot.torso
    rotation = torso.pitch_unwrapped  # > 0: rotated forward; 2*pi = one full front flip
    spin = torso.angular_velocity[1]  # > 0 = rotating forward (rad/s)
    height = torso.position[2]
    effort = -1e-3 * float(np.dot(action, action))
    if rotation < 2 * math.pi:
        # spin forward (the sum of this term over an episode is the rotation achieved);
        # jump high, and throw the foot up: a lifted leg carries the body over when it lies face down
        reward = spin + 1.5 * height + 1.0 * robot.foot_position[2] + effort
        if rotation > 1.5 * math.pi:
            # last quarter of the turn: open up and keep the torso high to land standing
            reward += 2.0 * height
        return reward
    # flip complete: stop turning at upright (no over-rotation) and stand up tall on the leg
    return 5.0 + 3.0 * min(height, 1.3) - 2.0 * abs(rotation - 2 * math.pi) + effort
