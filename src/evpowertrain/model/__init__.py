"""The physical model: drive cycles, road load, gearbox, machine maps, battery pack, torque
split, topologies, designs, sizing (mass and cost) and validated vehicle definitions."""
