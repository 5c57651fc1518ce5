"""FMI 2.0 and 3.0 Co-Simulation: reading model descriptions and driving FMU instances with fmpy."""
