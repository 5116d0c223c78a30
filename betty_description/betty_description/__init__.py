"""Betty's robot model: betty.yaml, its typed loader and the MJCF/URDF generators."""
from betty_description.model import ModelError, RobotModel, default, load  # noqa: F401
