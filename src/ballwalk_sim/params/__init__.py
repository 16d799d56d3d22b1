"""Each walker's named MJCF parameters and its plant loading (the lowest walker layer)."""
