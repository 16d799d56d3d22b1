"""Running scenarios in MuJoCo: scenario data, step logs, run folders, batches."""
