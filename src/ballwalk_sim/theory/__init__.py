"""The papers' reduced models and what they predict (no MuJoCo stepping here)."""
