import numpy as np


def compute_dense_reward(self, action) -> float:
    ee = self.robot.ee_position
    lock = self.lock.position
    goal = self.goal_position

    # 1. Reach the tip of the lock's lever, coming from above it.
    above = lock + np.array([0.0, 0.0, 0.02])
    reach_dist = np.linalg.norm(above - ee)
    reach_reward = 1.0 - np.tanh(10.0 * reach_dist)

    # 2. Turn the lever: its tip moves along x from its start towards the goal.
    #    Count the fraction of that way; turning further is fine.
    start_x = self.lock.init_position[0]
    travel = goal[0] - start_x
    if abs(travel) < 1e-6:
        travel = 1e-6
    progress = float(np.clip((lock[0] - start_x) / travel, 0.0, 1.0))

    action_penalty = 0.01 * float(np.sum(np.square(action[:3])))
    reward = 2.0 * reach_reward + 6.0 * progress - action_penalty
    if abs(lock[0] - goal[0]) <= 0.02 or progress >= 1.0:  # unlocked
        reward += 2.0
    return float(reward)
