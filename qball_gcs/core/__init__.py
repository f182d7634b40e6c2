"""Pure math: reference trajectories, flatness, settling time, model, estimator, fault logic.

Nothing in this package touches sockets, files, the environment or an event loop.
"""
