"""The tracking task: the quintic B-spline reference (Eqs. 17-23), the observation layout,
the Eq. 45 criteria and the compiled episode step.  Imports the robot and sim layers."""
