"""stable-baselines3 trainers for text2reward: ``sb3-ppo`` and ``sb3-sac``.

Importing this package imports neither torch nor stable-baselines3; the
trainers do, when they train.
"""

__version__ = "0.1.0"
