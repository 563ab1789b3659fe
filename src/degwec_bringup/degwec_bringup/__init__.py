"""Runner, command-line interface, MCAP recorder/replayer, reports and launch files of the DEG-WEC system."""
