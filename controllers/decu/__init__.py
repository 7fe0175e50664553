"""Digital electronic control unit (DECU) of the AGT-1500 fuel management system (seed 003)."""
