import math

import numpy as np


def compute_dense_reward(self, action) -> float:
    robot = self.robot
    torso = robot.torso
    if self.time < 1.5 * self.dt or not hasattr(self, "start_xy"):
        # first step of an episode: remember where the torso started
        self.start_xy = torso.position[:2].copy()
    drift = float(np.linalg.norm(torso.position[:2] - self.start_xy))
    # the front-right foot tip follows a 1 Hz up-and-down wave between 0.1 m and 0.35 m
    target = 0.225 + 0.125 * math.sin(2.0 * math.pi * 1.0 * self.time)
    foot = robot.front_right.foot_position[2]
    track = -4.0 * abs(foot - target)
    # the other three legs keep the body level and in place
    stay = -2.0 * drift - float(np.linalg.norm(torso.velocity[:2]))
    level = torso.up_z
    effort = -0.01 * float(np.dot(action, action))
    return 1.0 + track + stay + level + effort
