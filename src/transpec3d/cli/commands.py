"""Every command of the ``transpec3d`` group: its name and where it is defined.

A command's module is imported when that command runs (or ``--help`` lists it), not for
every command: one command's start does not pay for the other ten's imports.
"""

#: Command name -> ``module:attribute`` of its click command.
COMMANDS = {
    "annotate": "transpec3d.cli.annotate:annotate_command",
    "calibrate": "transpec3d.cli.calibrate:calibrate_command",
    "check": "transpec3d.cli.check:check_command",
    "demo": "transpec3d.cli.demo:demo_command",
    "evaluate": "transpec3d.cli.evaluate:evaluate_command",
    "export": "transpec3d.cli.export:export_command",
    "import-cloud": "transpec3d.cli.import_cloud:import_cloud_command",
    "project": "transpec3d.cli.project:project_command",
    "report": "transpec3d.cli.report:report_command",
    "simulate": "transpec3d.cli.simulate:simulate_command",
    "split": "transpec3d.cli.split:split_command",
}
