import numpy as np


def compute_dense_reward(self, action) -> float:
    ee = self.robot.ee_position
    button = self.button.position
    goal = self.goal_position

    # 1. Reach the front face of the button. Closing the gripper gives a flat
    #    surface to push with, so reward a closed gripper near the button.
    reach_dist = np.linalg.norm(button - ee)
    reach_reward = 1.0 - np.tanh(10.0 * reach_dist)
    closed = 1.0 - self.robot.gripper_openness

    # 2. Press the button in along +y: the fraction of the way from its start to the goal.
    start_y = self.button.init_position[1]
    travel = max(goal[1] - start_y, 1e-6)
    progress = float(np.clip((button[1] - start_y) / travel, 0.0, 1.0))

    action_penalty = 0.01 * float(np.sum(np.square(action[:3])))
    reward = 1.5 * reach_reward + 0.5 * reach_reward * closed + 6.0 * progress - action_penalty
    if button[1] >= goal[1] - 0.02:  # pressed in: success
        reward += 2.0
    return float(reward)
