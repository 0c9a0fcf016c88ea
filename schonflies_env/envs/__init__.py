"""The Gymnasium and SB3 layer: the single and vector environments, the residual-RL core
and rendering.  Depends on a policy protocol, never on the ``controllers`` package."""
