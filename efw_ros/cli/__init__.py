"""The ``efw`` command line: ``main`` (the entry point, argument parsing, exit statuses) and one
module per sub-command (modes, response, record, analyze, figures, demo). It is the top layer:
it may import every other part of efw_ros (core, interfaces, plotting, ros, analysis, paper),
and nothing imports it.
"""
