"""mission_export: FleetPlan -> MAVLink artefacts (files, uploads, setpoint streams) and a
simulated autopilot fleet to fly them. Reads a FleetPlan; never re-plans."""
