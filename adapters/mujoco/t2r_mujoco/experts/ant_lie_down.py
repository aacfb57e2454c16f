import numpy as np


def compute_dense_reward(self, action) -> float:
    torso = self.robot.torso
    # lower the torso towards resting height (~0.37 m with relaxed ankles), belly down
    low = -3.0 * max(0.0, torso.position[2] - 0.36)
    still = -0.5 * float(np.linalg.norm(torso.velocity)) - 0.1 * float(np.linalg.norm(torso.angular_velocity))
    level = torso.up_z
    effort = -0.05 * float(np.dot(action, action))
    return 1.0 + low + still + level + effort
