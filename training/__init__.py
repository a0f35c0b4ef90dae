"""Offline learning against the SITL's physics (env, rewards, curriculum, train, evaluate)."""

__all__: list[str] = []
