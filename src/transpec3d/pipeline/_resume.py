"""Which scenes of an earlier ``annotate`` run can be kept, and the manifest they go into.

A rerun keeps a scene whose manifest entry was made with the same parameters, rig hash and
tool, describes the same capture scene, and whose files are all present with the recorded
SHA-256; so a killed run followed by a rerun ends with the same manifest and files as one
uninterrupted run. :class:`SceneRecorder` records a run's finished scenes in the manifest
before their folders go into place, so that every scene folder in place has its entry.
"""

from __future__ import annotations

import concurrent.futures
import os
from collections.abc import Callable
from pathlib import Path

from transpec3d.capture.scenes import SceneJob
from transpec3d.dataset.layout import (
    Manifest,
    SceneEntry,
    read_manifest,
    scene_dir,
    scene_file_names,
    sha256_file,
    write_manifest,
)
from transpec3d.errors import InputError

#: ``dataset.json`` is rewritten once the finished scenes that wait for it are this share of
#: those it lists (and at the end): a run of n scenes then writes about 21 n entries in all,
#: not n² / 2, and a run killed meanwhile loses at most that share of its finished scenes.
WAITING_SHARE = 1 / 20


def reusable_entries(out: Path, manifest: Manifest, jobs: list[SceneJob]) -> dict:
    """Entries of the data set `out` that an earlier run left and that are still valid.

    Parameters
    ----------
    out : Path
        The data-set folder.
    manifest : Manifest
        This run's manifest (parameters, rig, tool) without scenes.
    jobs : list of SceneJob
        This run's scenes.

    Returns
    -------
    dict
        ``{scene id: SceneEntry}``; empty without a readable manifest.
    """
    try:
        old = read_manifest(out)
    except InputError:
        return {}
    # a manifest from before the discontinuity rule existed was made without one
    old_parameters = {"discontinuity": "off", "images": ["rectified"], "resolutions": ["full"],
                      "clouds": False, **old.parameters}
    if (old_parameters != manifest.parameters or old.rig != manifest.rig
            or old.tool != manifest.tool):
        return {}
    candidates = []
    for job in jobs:
        try:
            entry = old.scene(job.scene_id)
        except KeyError:
            continue
        # an entry from before the pixel counts were recorded is made again
        if (_entry_describes(entry, job) and entry.object_pixels is not None
                and entry.lr_disagreeing_pixels is not None):
            candidates.append(entry)
    with concurrent.futures.ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        intact = list(pool.map(lambda entry: _files_intact(out, entry), candidates))
    return {entry.id: entry for entry, ok in zip(candidates, intact, strict=True) if ok}


def write_sorted_manifest(out: Path, manifest: Manifest, entries: dict) -> None:
    """Write `manifest` with the scenes `entries` (by id), sorted by id."""
    manifest.scenes = [entries[scene_id] for scene_id in sorted(entries)]
    write_manifest(out, manifest)


class SceneRecorder:
    """Records a run's finished scenes in ``dataset.json``, then moves their folders into place.

    The manifest is one document, rewritten whole (atomically) to add a scene, so a rewrite
    after every scene would cost a run O(n²) in its n scenes (at 10⁴ scenes one rewrite takes
    longer than a scene). A rewrite therefore waits until the finished scenes waiting for it
    are :data:`WAITING_SHARE` of those the manifest lists (up to 20 listed, every scene is
    written at once); they wait in their temporary folders. A folder is moved into place only
    once a manifest listing its scene is written, so every scene folder in place has its
    entry; a run killed meanwhile loses the waiting scenes, whose temporary folders the next
    run removes before it annotates them again.

    Parameters
    ----------
    out : Path
        The data-set folder.
    manifest : Manifest
        This run's manifest; its ``scenes`` are set at each rewrite.
    kept : dict
        ``{scene id: SceneEntry}`` of the scenes kept from an earlier run; the manifest is
        written with them at once.
    move : callable
        ``move(temporary folder, scene folder)``: puts a recorded scene's files in place.

    Examples
    --------
    >>> import tempfile
    >>> out = Path(tempfile.mkdtemp())
    >>> recorder = SceneRecorder(out, Manifest(), {}, os.replace)
    >>> read_manifest(out).scenes
    []
    """

    def __init__(self, out: Path, manifest: Manifest, kept: dict,
                 move: Callable[[Path, Path], None]) -> None:
        self._out, self._manifest, self._move = out, manifest, move
        self._entries = dict(kept)
        self._waiting: list[tuple[Path, str]] = []
        self._rewrite()

    def add(self, entry: SceneEntry, folder: Path) -> None:
        """Record the finished scene `entry`, whose files are in the temporary `folder`."""
        self._entries[entry.id] = entry
        self._waiting.append((folder, entry.id))
        if len(self._waiting) >= WAITING_SHARE * (len(self._entries) - len(self._waiting)):
            self.flush()

    def flush(self) -> None:
        """Write the manifest with the waiting scenes, then move their folders into place
        (nothing when none waits)."""
        if self._waiting:
            self._rewrite()

    def _rewrite(self) -> None:
        write_sorted_manifest(self._out, self._manifest, self._entries)
        for folder, scene_id in self._waiting:
            self._move(folder, scene_dir(self._out, scene_id))
        self._waiting.clear()


def _entry_describes(entry: SceneEntry, job: SceneJob) -> bool:
    described = job.describe()
    return (entry.category == described["category"] and entry.objects == described["objects"]
            and entry.lightings == described["lightings"]
            and entry.table_angle_deg == described["table_angle_deg"])


def _files_intact(out: Path, entry: SceneEntry) -> bool:
    folder = scene_dir(out, entry.id)
    if not folder.is_dir():
        return False
    if set(scene_file_names(folder)) != set(entry.files):
        return False
    return all(sha256_file(folder / name) == digest for name, digest in entry.files.items())
