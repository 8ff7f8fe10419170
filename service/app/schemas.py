"""Pydantic response models of the HTTP API."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field


class HealthResponse(BaseModel):
    """Liveness: the process is up and serving."""

    status: Literal["ok"] = "ok"


class RobotListResponse(BaseModel):
    """Names accepted wherever the API takes a robot."""

    robots: list[str]


class RobotResponse(BaseModel):
    """One robot's joints and limits. Angles in rad, velocities in rad/s, accelerations in rad/s²."""

    name: str
    description: str
    dof: int = Field(ge=1)
    joint_names: list[str]
    joint_types: list[Literal["revolute", "continuous", "prismatic"]]
    joint_limits_rad: list[tuple[float, float]] = Field(description="(lower, upper) per joint.")
    velocity_limits_rad_s: list[float]
    acceleration_limits_rad_s2: list[float]
    workspace_dim: Literal[2, 3] = Field(description="2: planar (top view); 3: spatial.")
    urdf_sha256: str = Field(description="SHA-256 of the URDF text served at /robots/{name}/urdf.")
