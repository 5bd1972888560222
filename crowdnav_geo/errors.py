"""Exceptions raised for bad input. Each message names the file, line or key at fault."""

from __future__ import annotations


class CrowdGeoError(Exception):
    """Base class of every crowdnav-geo error."""


class ConfigError(CrowdGeoError, ValueError):
    """An unknown key, a wrong type or an impossible value in a configuration."""


class DatasetError(CrowdGeoError, ValueError):
    """A malformed trajectory file, or a dataset that cannot be found."""


class DatasetNotFoundError(DatasetError, FileNotFoundError):
    """The ETH/UCY files are not where the loader looked; the message says how to fetch them."""


class ChecksumError(DatasetError):
    """A downloaded or cached file does not match its shipped SHA-256."""


class CheckpointError(CrowdGeoError, ValueError):
    """A checkpoint that is corrupt, from another architecture, or has wrong shapes."""


class TrainingError(CrowdGeoError, RuntimeError):
    """Training that cannot give usable weights: a loss that diverged to NaN or inf."""


class SimulationError(CrowdGeoError, ValueError):
    """An impossible scene: overlapping spawns, a goal inside a wall, NaN or inf state."""


class MissingDependencyError(CrowdGeoError, ImportError):
    """An optional dependency is not installed; the message names the extra that installs it."""
