import numpy as np


def compute_dense_reward(self, action) -> float:
    torso = self.robot.torso
    # forward progress: the torso's x velocity (m/s)
    forward = torso.velocity[0]
    # staying upright and high enough to keep hopping
    alive = 1.0 if self.robot.is_healthy else 0.0
    upright = -0.5 * torso.pitch ** 2
    effort = -1e-3 * float(np.dot(action, action))
    return 2.0 * forward + alive + upright + effort
