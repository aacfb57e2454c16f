import numpy as np


def compute_dense_reward(self, action) -> float:
    ee = self.robot.ee_position
    puck = self.puck.position
    goal = self.goal_position

    # 1. Reach the puck (the fingers around it make sweeping reliable).
    reach_dist = np.linalg.norm(puck - ee)
    reach_reward = 1.0 - np.tanh(10.0 * reach_dist)

    # 2. Move the puck towards the hole in the x-y plane.
    hole_dist = np.linalg.norm(puck[:2] - goal[:2])
    init_dist = max(np.linalg.norm(self.puck.init_position[:2] - goal[:2]), 1e-6)
    progress = float(np.clip(1.0 - hole_dist / init_dist, 0.0, 1.0))

    action_penalty = 0.01 * float(np.sum(np.square(action[:3])))
    reward = 2.0 * reach_reward + 6.0 * progress - action_penalty
    if hole_dist <= 0.05:  # the puck is in the hole: success
        reward += 2.0
    return float(reward)
