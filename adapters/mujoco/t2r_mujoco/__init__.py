"""text2reward adapter for MuJoCo locomotion: gymnasium ``Hopper-v5`` and ``Ant-v5``.

Importing this package is cheap: mujoco and gymnasium are imported only when an
env or a view is built. The plugin module is :mod:`t2r_mujoco.plugin`; the
abstraction is :class:`t2r_mujoco.abstraction.MuJoCoLocomotion`.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
