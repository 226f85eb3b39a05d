"""The MPC problem and its solvers."""
