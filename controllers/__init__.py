"""ECU controllers (virtual ECUs). They never import ``plant_models`` nor the rig's bus, codec or log."""
