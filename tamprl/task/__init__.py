"""Symbolic task planning: PDDL parsing, grounding, FF (in process), Fast Downward backend."""
