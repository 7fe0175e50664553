"""FHEV powertrain of seed 000: engine, ISG, main clutch hydraulics, driveline, composite."""
