"""Physics plant models of the rigs. They never import ``controllers`` nor the rig's bus, codec or log."""
