import numpy as np


def compute_dense_reward(self, action) -> float:
    ee = self.robot.ee_position
    handle = self.window.handle_position
    goal = self.goal_position

    # 1. Reach the window handle.
    reach_dist = np.linalg.norm(handle - ee)
    reach_reward = 1.0 - np.tanh(10.0 * reach_dist)

    # 2. Slide the window shut: only the x coordinate of the handle matters.
    slide_dist = abs(handle[0] - goal[0])
    init_dist = max(abs(self.window.init_handle_position[0] - goal[0]), 1e-6)
    progress = float(np.clip(1.0 - slide_dist / init_dist, 0.0, 1.0))

    action_penalty = 0.01 * float(np.sum(np.square(action[:3])))
    reward = 2.0 * reach_reward + 6.0 * progress - action_penalty
    if slide_dist <= 0.05:  # the window is closed: success
        reward += 2.0
    return float(reward)
