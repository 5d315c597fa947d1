"""The composition of a ``rovpilot run``: the pieces of the lower layers put together for
one mission flight (``fly_mission``) or the service (``start_service``), with the built-in
firmware_sim where no autopilot is named. The CLI parses, calls one of these, prints."""
