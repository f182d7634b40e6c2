"""The shell around the core: links, MAVLink codec, vehicle protocol, setpoint streaming."""
