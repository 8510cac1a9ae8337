"""Every problem of a capture directory at once: :func:`check_capture` and :class:`Problem`.

The readers of this package stop at the first problem; :func:`check_capture` calls them file
by file, catches their errors and goes on, so one run lists every problem, each with the file
and what to do, under the same rules as ``calibrate`` and ``annotate``. It adds what no
reader checks on its own: keys a file does not know (with the nearest known one), sizes that
disagree across lightings, the PLY types, raster indices that are duplicated, out of range or
not a pinhole view of their points, NaN points, extra files, materials outside the table, and
a table angle at which sensor2 looks at the side sensor1 did not scan.

The checks live by what they read: :mod:`._check_keys` (the YAML keys), :mod:`._check_calibration`,
:mod:`._check_scenes`, :mod:`._check_clouds` (sensor1's raster cloud) and :mod:`._check_images`
(sensor2's images); :mod:`._findings` collects their :class:`Problem` records.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from transpec3d.capture import layout
from transpec3d.capture._check_calibration import calibration_started, check_calibration
from transpec3d.capture._check_clouds import pinhole_residuals
from transpec3d.capture._check_keys import CAPTURE_KEYS, Key, check_keys
from transpec3d.capture._check_scenes import check_scenes
from transpec3d.capture._findings import ERROR, WARNING, Findings, Problem, extra_files
from transpec3d.capture.settings import read_capture_settings
from transpec3d.errors import InputError, TranspecError
from transpec3d.io.yamlio import load_yaml
from transpec3d.rig.rigfile import load_rig

__all__ = ["ERROR", "PURPOSES", "WARNING", "CaptureProblems", "Problem", "SoundCapture",
           "check_capture", "errors_of", "pinhole_residuals", "refuse_errors"]

#: What the checks are for: ``check`` (everything; missing calibration inputs are warnings),
#: ``annotate`` (capture.yaml, scenes, rig), ``calibrate`` (capture.yaml, calibration/).
#: (A capture without any calibration input is meant for a given rig: for ``check`` its
#: missing inputs are warnings.)
PURPOSES = ("check", "annotate", "calibrate")


def check_capture(capture_dir: str | os.PathLike, rig_path: str | os.PathLike | None = None,
                  *, known_materials, purpose: str = "check") -> list[Problem]:
    """Read a whole capture without annotating it and list every problem.

    Parameters
    ----------
    capture_dir : str or os.PathLike
        The capture directory (docs/design.md §6.1).
    rig_path : str or os.PathLike, optional
        A rig file: the images' sizes, sensor1's raster and the table angles are checked
        against it.
    known_materials : iterable of str
        The material names of the material table (an object of another material is a
        warning; ``annotate --mask-occluders auto`` then masks its scene).
    purpose : {'check', 'annotate', 'calibrate'}
        Which inputs to check (:data:`PURPOSES`).

    Returns
    -------
    list of Problem
        Errors first, then warnings, each in the order found; empty for a sound capture.

    Examples
    --------
    >>> import tempfile
    >>> from transpec3d.io.yamlio import save_yaml
    >>> root = Path(tempfile.mkdtemp())
    >>> save_yaml(root / "capture.yaml", {"format_version": 1, "backgrund": "none"})
    >>> for problem in check_capture(root, known_materials=["glass"], purpose="annotate"):
    ...     print(problem.severity, problem.file, problem.key, problem.message, sep=" | ")
    error | scenes | None | no scenes folder in the capture
    warning | capture.yaml | backgrund | unknown key
    >>> check_capture(root, known_materials=["glass"], purpose="annotate")[-1].hint
    'did you mean background?'
    """
    return _examine(capture_dir, rig_path, known_materials, purpose)[0]


def _examine(capture_dir, rig_path, known_materials, purpose: str) -> tuple[list, list]:
    """:func:`check_capture`'s problems and the scene jobs the checks read on the way."""
    if purpose not in PURPOSES:
        raise TranspecError(f"purpose: expected one of {', '.join(PURPOSES)}, got {purpose!r}")
    findings = Findings(Path(capture_dir))
    root = findings.root
    if not root.is_dir():
        findings.attempt(read_capture_settings, root,
                         hint="give the capture directory, the folder of capture.yaml")
        return findings.sorted(), []
    rig = None
    if rig_path is not None:
        rig = findings.attempt(load_rig, rig_path, hint="write it with transpec3d calibrate")
    settings = _check_capture_yaml(findings, purpose)
    _check_sensor1_material_kinds(findings, settings, rig, rig_path, set(known_materials))
    if purpose != "annotate":
        started = calibration_started(root / layout.CALIBRATION_DIR)
        check_calibration(findings, settings,
                          ERROR if purpose == "calibrate" or started else WARNING)
    jobs = [] if purpose == "calibrate" else check_scenes(findings, rig, set(known_materials))
    _check_top_level(findings)
    return findings.sorted(), jobs


def errors_of(problems) -> list[Problem]:
    """The errors among `problems`."""
    return [problem for problem in problems if problem.severity == ERROR]


class CaptureProblems(InputError):
    """A capture with errors (raised by :func:`refuse_errors`): one error names its file, as
    the readers do; several are listed one line each under the capture's name."""

    def __init__(self, root, problems):
        self.problems = list(problems)
        if len(self.problems) == 1:
            problem = self.problems[0]
            key = f"{problem.key}: " if problem.key else ""
            hint = f" ({problem.hint})" if problem.hint else ""
            super().__init__(Path(root) / problem.file, f"{key}{problem.message}{hint}")
            return
        lines = "\n".join(f"  {problem.line()}" for problem in self.problems)
        super().__init__(root, f"{len(self.problems)} errors, nothing was written "
                               f"(transpec3d check lists the warnings too):\n{lines}")


@dataclass(frozen=True)
class SoundCapture:
    """A capture that :func:`refuse_errors` let through.

    Attributes
    ----------
    warnings : list of Problem
    jobs : list of SceneJob
        Its data-set scenes sorted by id, as :func:`transpec3d.capture.scenes.scene_jobs`
        gives them (from the scene.yaml files the checks read; empty for ``calibrate``).
    """

    warnings: list
    jobs: list


def refuse_errors(capture_dir, rig_path=None, *, known_materials, purpose: str) -> SoundCapture:
    """:func:`check_capture`, raising :class:`CaptureProblems` when it finds an error.

    Returns
    -------
    SoundCapture
        The warnings and the scenes.

    Examples
    --------
    >>> import tempfile
    >>> refuse_errors(tempfile.mkdtemp(), known_materials=[], purpose="annotate")
    ... # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    transpec3d.capture.check.CaptureProblems: ...: 2 errors, nothing was written ...
    """
    problems, jobs = _examine(capture_dir, rig_path, known_materials, purpose)
    if errors_of(problems):
        raise CaptureProblems(capture_dir, errors_of(problems))
    return SoundCapture(warnings=problems, jobs=jobs)


def _check_sensor1_material_kinds(findings: Findings, settings, rig, rig_path, known: set):
    """Sensor1's figures per material must name kinds of the material table."""
    stated = []
    if settings is not None:
        stated += [(findings.root / layout.CAPTURE_FILE, f"sensor1.materials.{kind}")
                   for kind in settings.sensor1_materials]
    if rig is not None and rig.uncertainty is not None:
        stated += [(Path(rig_path), f"uncertainty.sensor1_materials.{kind}")
                   for kind in rig.uncertainty.sensor1_materials]
    for path, key in stated:
        if key.rsplit(".", 1)[1] not in known:
            findings.add(ERROR, path, key, "unknown material kind",
                         f"one of {', '.join(sorted(known))}")


def _check_capture_yaml(findings: Findings, purpose: str):
    path = findings.root / layout.CAPTURE_FILE
    config = findings.attempt(load_yaml, path, hint="every capture needs capture.yaml with "
                                                    "format_version: 1")
    if config is None:
        return None
    schema = dict(CAPTURE_KEYS)
    if purpose == "annotate":
        schema["specimens"] = Key(dict)  # annotate reads no specimen dimensions
    check_keys(findings, config, schema, path)
    return findings.attempt(read_capture_settings, findings.root,
                            hint="fix the key in capture.yaml (docs/design.md §6.1)")


def _check_top_level(findings: Findings) -> None:
    extra_files(findings, findings.root, {layout.CAPTURE_FILE, layout.CALIBRATION_DIR,
                                          layout.SCENES_DIR, "truth", "rig.yaml"})
