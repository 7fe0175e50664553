"""Vehicle control unit (VCU) of the parallel-hybrid tractor rig (seed 004): mode logic and the PI loops."""
