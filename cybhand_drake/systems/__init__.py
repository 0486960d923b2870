"""The closed loop's LeafSystems, each convertible to AutoDiffXd."""
