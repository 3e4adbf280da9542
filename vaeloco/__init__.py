"""vaeloco: the command line and the launcher that runs the services together."""
