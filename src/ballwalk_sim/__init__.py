"""ballwalk-sim: put reduced-model predictions of legged gaits next to full MuJoCo simulation."""

from ballwalk_sim import deterministic_qp  # noqa: F401  (before anything imports proxsuite)

__version__ = "0.1.0"
