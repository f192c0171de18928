"""The simulated worlds, in PyBullet (DIRECT mode), independent of ROS.

Two plants share one interface (:class:`Plant`): ``step(commands)`` advances one control
period (``substeps`` physics steps, the commands held), ``measure()`` returns what the
sensors see. Every vector is in the world frame; wrenches are (force [N], moment [N m]).

- :class:`ChainPlant` (:mod:`~mic_sim_bridge.plants.chain`): the paper's Sec. IV system,
  m1 -k1,b1- m2 -k2,b2- m3 and a wall: three prismatic joints along world x, the springs and
  the wall's penalty force (Eq. 23) applied as joint forces every physics step.
- :class:`MultibodyPlant` (:mod:`~mic_sim_bridge.plants.multibody`): URDF arms on fixed
  bases, a free box held through compliant 6-DOF spring-dampers (or fixed constraints), a
  wall (penalty on the box's corners, or Bullet's contact solver).

:mod:`~mic_sim_bridge.plants.base` holds the interface, the measurement and
:class:`PlantError`; :mod:`~mic_sim_bridge.plants.bullet` the PyBullet import and the world
set-up both plants start from; :mod:`~mic_sim_bridge.plants.factory` :func:`make_plant`.
"""

from mic_sim_bridge.plants.base import ArmMeasurement, Measurement, Plant, PlantError
from mic_sim_bridge.plants.chain import ChainPlant
from mic_sim_bridge.plants.factory import make_plant
from mic_sim_bridge.plants.multibody import MultibodyPlant

__all__ = [
    "ArmMeasurement",
    "ChainPlant",
    "Measurement",
    "MultibodyPlant",
    "Plant",
    "PlantError",
    "make_plant",
]
