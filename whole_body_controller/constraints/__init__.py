"""Constraints of the QP (eq. 1-9, 12), one file per constraint."""

from .base import Constraint
from .contact_force_bound import ContactForceBound
from .coupled_force_bound import CoupledForceBound
from .equation_of_motion import EquationOfMotion
from .joint_position_limit import JointPositionLimit
from .joint_velocity_limit import JointVelocityLimit
from .obstacle_avoidance import ObstacleAvoidance
from .rigid_contact import RigidContact, contact_basis
from .torque_limit import TorqueLimit

__all__ = ["Constraint", "ContactForceBound", "CoupledForceBound", "EquationOfMotion",
           "JointPositionLimit", "JointVelocityLimit", "ObstacleAvoidance", "RigidContact",
           "TorqueLimit", "contact_basis"]
