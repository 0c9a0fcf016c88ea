"""The simulation: faults (Eqs. 26-27, 44), scenarios as data and the plant (a batch of
robots under a zero-order hold).  Imports the robot layer only."""
