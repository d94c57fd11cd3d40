"""Moving obstacles: detection from depth, Kalman multi-target tracking, the
Markov-chain predictor and collision / intrusion prediction. No PyBullet."""
