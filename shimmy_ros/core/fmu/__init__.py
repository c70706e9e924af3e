"""The plant as a Functional Mock-up Unit (FMI 2.0 co-simulation, C sources inside)."""
