"""AGT-1500 electro-mechanical fuel system (seed 003): fuel metering, IGV and PTS servo actuators."""
