import numpy as np


def compute_dense_reward(self, action) -> float:
    ee = self.robot.ee_position
    handle = self.drawer.handle_position
    goal = self.goal_position

    # 1. Reach the handle. Weight x and y more than z, so the gripper first gets
    #    above the handle and then comes down onto it instead of ramming it.
    reach_dist = np.linalg.norm((handle - ee) * np.array([3.0, 3.0, 1.0]))
    reach_reward = 1.0 - np.tanh(5.0 * reach_dist)

    # 2. Pull the handle towards the open position (the goal), as a fraction of the way.
    open_dist = np.linalg.norm(handle - goal)
    init_dist = max(np.linalg.norm(self.drawer.init_handle_position - goal), 1e-6)
    progress = float(np.clip(1.0 - open_dist / init_dist, 0.0, 1.0))

    # 3. Keep the actions small (smooth motion).
    action_penalty = 0.01 * float(np.sum(np.square(action[:3])))

    reward = 2.0 * reach_reward + 6.0 * progress - action_penalty
    if open_dist <= 0.03:  # the drawer is open: success
        reward += 2.0
    return float(reward)
