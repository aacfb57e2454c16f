import numpy as np


def compute_dense_reward(self, action) -> float:
    robot = self.robot
    torso = robot.torso
    # lower the torso towards its resting height (~0.37 m with relaxed ankles), belly down
    low = -5.0 * max(0.0, torso.position[2] - 0.36)
    # relaxed ankles (|angle| near its lower limit 0.52) let the body down
    relax = -float(np.mean([abs(leg.ankle.angle) - 0.52 for leg in robot.legs]))
    still = -float(np.linalg.norm(torso.velocity)) - 0.1 * float(np.linalg.norm(torso.angular_velocity))
    level = torso.up_z
    effort = -0.01 * float(np.dot(action, action))
    return 1.0 + low + relax + still + level + effort
