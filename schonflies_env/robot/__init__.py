"""The robot model: parameters (Table I), compiled kernels, kinematics (Eqs. 1-7) and
dynamics (Eqs. 8-16).  The bottom layer: imports nothing else of the project."""
