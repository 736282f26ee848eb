"""Closed-loop simulation: scenarios, the true plant (Pinocchio, C or MuJoCo), the sampled-data
loop, Table 3, fault injection and Monte Carlo campaigns."""
