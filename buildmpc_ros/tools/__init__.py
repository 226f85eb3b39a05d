"""Tools: the ``buildmpc`` command line, closed-loop runs, bag tools, training, studies."""
