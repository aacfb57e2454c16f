import math

import numpy as np


def compute_dense_reward(self, action) -> float:
    robot = self.robot
    torso = robot.torso
    if self.time < 1.5 * self.dt or not hasattr(self, "start_xy"):
        # first step of an episode: remember where the torso started
        self.start_xy = torso.position[:2].copy()
    drift = float(np.linalg.norm(torso.position[:2] - self.start_xy))
    # the front-right foot tip follows a 1 Hz up-and-down wave between 0.15 m and 0.4 m
    target = 0.275 + 0.125 * math.sin(2.0 * math.pi * 1.0 * self.time)
    foot = robot.front_right.foot_position[2]
    track = -4.0 * abs(foot - target)
    # the other three legs carry the body: swinging the front-left and back-right legs towards
    # the front-right corner (their hips) moves the support under the body's centre
    support = -0.5 * abs(robot.front_left.hip.angle + 0.5) - 0.5 * abs(robot.back_right.hip.angle - 0.5)
    # stay in place, steady and level
    stay = -5.0 * drift - 2.0 * float(np.linalg.norm(torso.velocity))
    level = torso.up_z
    effort = -0.01 * float(np.dot(action, action))
    return 1.0 + track + support + stay + level + effort
