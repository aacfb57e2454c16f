import numpy as np


def compute_dense_reward(self, action) -> float:
    ee = self.robot.ee_position
    handle = self.door.handle_position
    goal = self.goal_position

    # 1. Reach the door's handle (the door starts wide open).
    reach_dist = np.linalg.norm(handle - ee)
    reach_reward = 1.0 - np.tanh(10.0 * reach_dist)

    # 2. Swing the door shut: the handle moves towards its closed position.
    close_dist = np.linalg.norm(handle - goal)
    init_dist = max(np.linalg.norm(self.door.init_handle_position - goal), 1e-6)
    progress = float(np.clip(1.0 - close_dist / init_dist, 0.0, 1.0))

    action_penalty = 0.01 * float(np.sum(np.square(action[:3])))
    reward = 2.0 * reach_reward + 6.0 * progress - action_penalty
    if close_dist <= 0.08:  # closed: success
        reward += 2.0
    return float(reward)
