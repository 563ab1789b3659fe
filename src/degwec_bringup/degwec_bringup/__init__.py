"""Runner, command line, MCAP recorder/replayer, reports and launch files of the DEG-WEC."""
