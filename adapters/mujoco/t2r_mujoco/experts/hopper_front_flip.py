import math

import numpy as np


def compute_dense_reward(self, action) -> float:
    torso = self.robot.torso
    rotation = torso.pitch_unwrapped  # > 0: rotated forward; 2*pi = one full front flip
    spin = torso.angular_velocity[1]  # > 0 = rotating forward (rad/s)
    height = torso.position[2]
    effort = -1e-3 * float(np.dot(action, action))
    if rotation < 2 * math.pi:
        # spin forward (the sum of this term over an episode is the rotation achieved);
        # a high torso leaves room to turn
        return spin + 0.5 * height + effort
    # flip complete: land upright and tall
    return 5.0 + 2.0 * math.cos(torso.pitch) + height + effort
