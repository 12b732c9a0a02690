"""The pipeline core: capture I/O, fit, angles, torques, comfort, vibration, gap, batch, CLI."""
from skeletons.errors import PostureError as PostureError

from .types import Capture as Capture, Motion as Motion
