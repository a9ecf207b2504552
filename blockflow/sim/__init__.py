"""What replaces the world in simulation: plants (robot, rod, Hall board), device emulators
(URG, fLink), the world's geometry, the operator and the scenario's figures."""
