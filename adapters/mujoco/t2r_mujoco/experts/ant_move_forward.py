import numpy as np


def compute_dense_reward(self, action) -> float:
    torso = self.robot.torso
    forward = torso.velocity[0]  # m/s along +x
    sideways = -0.5 * abs(torso.velocity[1])
    alive = 1.0 if self.robot.is_healthy else 0.0
    upright = 0.5 * torso.up_z
    effort = -0.05 * float(np.dot(action, action))
    return 2.0 * forward + sideways + alive + upright + effort
