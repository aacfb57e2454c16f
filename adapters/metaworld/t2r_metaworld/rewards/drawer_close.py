import numpy as np


def compute_dense_reward(self, action) -> float:
    ee = self.robot.ee_position
    handle = self.drawer.handle_position
    goal = self.goal_position

    # 1. Reach the front of the drawer (its handle) to push it.
    reach_dist = np.linalg.norm(handle - ee)
    reach_reward = 1.0 - np.tanh(10.0 * reach_dist)

    # 2. Push the drawer in: the handle moves towards the closed position (the goal).
    close_dist = np.linalg.norm(handle - goal)
    init_dist = max(np.linalg.norm(self.drawer.init_handle_position - goal), 1e-6)
    progress = float(np.clip(1.0 - close_dist / init_dist, 0.0, 1.0))

    # 3. Keep the actions small (smooth motion).
    action_penalty = 0.01 * float(np.sum(np.square(action[:3])))

    reward = 2.0 * reach_reward + 6.0 * progress - action_penalty
    if close_dist <= 0.065:  # the drawer is closed: success
        reward += 2.0
    return float(reward)
