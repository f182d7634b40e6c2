"""Loopback tests with real sockets (a package, so its conftest does not shadow tests/conftest)."""
