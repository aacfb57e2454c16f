import numpy as np


def compute_dense_reward(self, action) -> float:
    ee = self.robot.ee_position
    handle = self.handle.position
    goal = self.goal_position

    # 1. Reach the end of the handle, which points sideways (along x).
    reach_dist = np.linalg.norm(handle - ee)
    reach_reward = 1.0 - np.tanh(10.0 * reach_dist)

    # 2. Press it down: only the height matters. Count the fraction of the way
    #    from the start height to the goal height; pressing further is fine.
    start_z = self.handle.init_position[2]
    travel = max(start_z - goal[2], 1e-6)
    progress = float(np.clip((start_z - handle[2]) / travel, 0.0, 1.0))

    action_penalty = 0.01 * float(np.sum(np.square(action[:3])))
    reward = 2.0 * reach_reward + 6.0 * progress - action_penalty
    if handle[2] <= goal[2] + 0.05:  # pressed down to the goal height
        reward += 2.0
    return float(reward)
