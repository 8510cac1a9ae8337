"""``transpec3d check``: every problem of a capture at once, before ``calibrate`` or
``annotate`` reads it (the rules: :mod:`transpec3d.capture.check`; the material table:
:mod:`transpec3d.dataset.materials`)."""

from __future__ import annotations

import os
from dataclasses import dataclass

from transpec3d.capture.check import ERROR, Problem, SoundCapture, check_capture, refuse_errors
from transpec3d.dataset.materials import MATERIAL_KINDS


@dataclass(frozen=True)
class CheckResult:
    """What :func:`check_capture_dir` found.

    Attributes
    ----------
    problems : list of Problem
        Errors first, then warnings.
    """

    problems: list

    @property
    def errors(self) -> list[Problem]:
        return [p for p in self.problems if p.severity == ERROR]

    @property
    def warnings(self) -> list[Problem]:
        return [p for p in self.problems if p.severity != ERROR]


def check_capture_dir(capture_dir: str | os.PathLike,
                      rig_path: str | os.PathLike | None = None) -> CheckResult:
    """Check a whole capture (and a rig file) without annotating it.

    Parameters
    ----------
    capture_dir : str or os.PathLike
    rig_path : str or os.PathLike, optional
        Sizes, sensor1's raster and the table angles are checked against it.

    Returns
    -------
    CheckResult

    Examples
    --------
    >>> import tempfile
    >>> check_capture_dir(tempfile.mkdtemp()).errors[0].message  # doctest: +ELLIPSIS
    'no such file...'
    """
    return CheckResult(check_capture(capture_dir, rig_path, known_materials=MATERIAL_KINDS))


def refuse_unsound_capture(capture_dir, rig_path=None, *, purpose: str) -> SoundCapture:
    """Run the checks of `purpose` (``annotate`` or ``calibrate``) before it writes anything.

    Returns
    -------
    SoundCapture
        The warnings, and the scenes to annotate.

    Raises
    ------
    transpec3d.capture.check.CaptureProblems
        Every error, one line each.
    """
    return refuse_errors(capture_dir, rig_path, known_materials=MATERIAL_KINDS, purpose=purpose)
