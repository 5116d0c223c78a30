"""Betty's robot model: betty.yaml, its typed loader and the MJCF/URDF generators."""
from betty_description.model import ModelError  # noqa: F401
from betty_description.model import RobotModel  # noqa: F401
from betty_description.model import default  # noqa: F401
from betty_description.model import load  # noqa: F401
