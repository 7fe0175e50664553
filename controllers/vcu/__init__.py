"""Vehicle control unit (VCU) of the FHEV engine-start rig (seed 000): the coordinated engine start."""
