"""Imports every command module so that each registers itself on the group."""

# One line per command module; each module decorates its command with ``@cli.command``.
from transpec3d.cli import evaluate  # noqa: F401
from transpec3d.cli import calibrate  # noqa: F401
from transpec3d.cli import annotate  # noqa: F401
from transpec3d.cli import split  # noqa: F401
from transpec3d.cli import report  # noqa: F401
from transpec3d.cli import project  # noqa: F401
from transpec3d.cli import demo  # noqa: F401
from transpec3d.cli import simulate  # noqa: F401
