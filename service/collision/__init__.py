"""Collision checking: exact (FCL) and fast batched (numpy), for configurations and motions."""

from service.collision.fast_checker import FastCollisionChecker
from service.collision.fcl_checker import FCLCollisionChecker
from service.collision.motion import (
    MotionResolution,
    check_motion,
    check_motions,
    check_motions_validated,
    motion_step_counts,
)
from service.collision.options import CollisionOptions

__all__ = ["CollisionOptions", "FCLCollisionChecker", "FastCollisionChecker", "MotionResolution", "check_motion",
           "check_motions", "check_motions_validated", "motion_step_counts"]
