"""Learning and evaluation: the env, agents, trainer (docs/design.md)."""
