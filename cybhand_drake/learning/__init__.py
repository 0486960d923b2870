"""Learning the inverse Jacobian: training patterns, the network, its training and figures."""
