import math

import numpy as np


def compute_dense_reward(self, action) -> float:
    torso = self.robot.torso
    rotation = -torso.pitch_unwrapped  # > 0: rotated backward; 2*pi = one full back flip
    height = torso.position[2]
    spin = -torso.angular_velocity[1]  # > 0 = rotating backward
    effort = -1e-3 * float(np.dot(action, action))
    if rotation < 2 * math.pi:
        # rotate backward as fast as possible; a high torso leaves room to turn
        return 2.0 * min(rotation, 2 * math.pi) / (2 * math.pi) + 0.5 * spin + height + effort
    # flip complete: land and stay upright and tall, stop spinning
    upright = math.cos(torso.pitch)
    return 4.0 + 2.0 * upright + 2.0 * height - 0.2 * abs(spin) + effort
