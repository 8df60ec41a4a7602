"""Cost terms of the QP (eq. 10), one file per task."""

from .base import Task
from .contact_force_task import ContactForceTask
from .frame_task import FrameReference, FrameTask
from .min_jerk_task import MinJerkTask
from .posture_task import PostureTask
from .regularization import Regularization

__all__ = ["Task", "ContactForceTask", "FrameReference", "FrameTask", "MinJerkTask", "PostureTask",
           "Regularization"]
