"""qball-sitl: a simulated Qball-X4 that speaks MAVLink like a real autopilot."""
