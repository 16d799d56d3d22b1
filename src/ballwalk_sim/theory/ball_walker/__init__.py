"""Zheng & Yamane ball walker: linear model, LQR, collision QP, cyclic gait, swing-leg reset."""
