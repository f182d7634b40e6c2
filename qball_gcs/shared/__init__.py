"""What qball_gcs and sitl both need: the event log, URL parsing, rotations, the one compiled RK4
(rk4) and the decorator every numba kernel is compiled with (compiled)."""
