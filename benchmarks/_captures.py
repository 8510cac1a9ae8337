"""The simulated captures the benchmark scripts share, made once and reused by later runs
(imported from beside them; not a benchmark)."""

from __future__ import annotations

import hashlib
import json
import shutil
import time
from pathlib import Path

OUT = Path(__file__).resolve().parents[1] / "bench_out"


def ensure_capture(folder: Path, scenes: int, lightings: int, *, scale: float = 1.0,
                   ideal: bool = False, seed: int = 0, rig_config: dict | None = None) -> Path:
    """Simulate a capture into `folder` unless an earlier run left a matching one.

    A marker file names what was simulated (scenes, lightings, scale, ideal or imperfect
    rig, the seed when not 0, a digest of `rig_config`'s overrides when given), so a capture
    of other settings, or one a run left half-written, is made again.
    """
    overrides = ("-" + hashlib.sha256(json.dumps(rig_config, sort_keys=True).encode())
                 .hexdigest()[:12]) if rig_config else ""
    marker = folder / (f".complete-{scenes}x{lightings}x{scale:g}-{'ideal' if ideal else 'room'}"
                       + (f"-seed{seed}" if seed else "") + overrides)
    if marker.is_file():
        return folder
    if folder.exists():
        shutil.rmtree(folder)
    from transpec3d.pipeline.simulate import SimulateParams, simulate_capture

    start = time.perf_counter()
    simulate_capture(folder, SimulateParams(scenes=scenes, lightings=lightings, seed=seed,
                                            scale=scale, ideal=ideal, rig_config=rig_config))
    print(f"simulated {folder.name} in {time.perf_counter() - start:.0f} s (once)", flush=True)
    marker.touch()
    return folder
