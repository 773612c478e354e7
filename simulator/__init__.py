"""The bundled kinematic town simulator: town, lights, bicycle dynamics, NPC drivers, World."""
