"""c2g runtime library: robots, workspaces, collision checking and (later) the planning service."""

__version__ = "0.1.0"
