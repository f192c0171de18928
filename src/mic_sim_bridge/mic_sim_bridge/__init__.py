"""PyBullet simulation bridge (``sim_node``) and scenario runner (``mic_run``) of the MIC suite."""

__version__ = "0.1.0"
