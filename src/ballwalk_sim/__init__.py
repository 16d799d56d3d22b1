"""ballwalk-sim: put reduced-model predictions of legged gaits next to full MuJoCo simulation."""

__version__ = "0.1.0"
