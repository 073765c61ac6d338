"""Studies built on plans and rides: sweeps, calibration, fitness, the paper's examples."""
