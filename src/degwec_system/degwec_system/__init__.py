"""``degwec run``: the node processes, their parameters, the run monitor and the summary."""
