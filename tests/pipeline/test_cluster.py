"""``annotate --scheduler``: the same data set on a Dask cluster as from the local pool.

Eight tiny analytic scenes (one lighting each) keep the clusters' start-up the main cost. The
manifest records neither times nor where a scene ran (the summary does), so the data sets
compare byte for byte, ``dataset.json`` included.
"""

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import cloudpickle
import pytest

from transpec3d.errors import ParameterError
from transpec3d.pipeline import _dask, _pool
from transpec3d.pipeline.annotate import annotate_capture

import synthetic_capture as sc

SCENES = 8
CLI = [sys.executable, "-c", "import sys; from transpec3d.cli import main; sys.exit(main())"]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """A capture, its rig and the data set the local pool of two workers makes of it."""
    root = tmp_path_factory.mktemp("cluster")
    rig = sc.make_rig()
    capture = sc.make_capture(root / "capture", rig, SCENES, 1)
    rig_path = sc.save_test_rig(root / "rig.yaml", rig)
    result = annotate_capture(capture, rig_path, root / "pool", workers=2)
    assert len(result.placement.tasks_per_worker) == 2
    return capture, rig_path, _tree(root / "pool")


def _tree(root: Path) -> dict:
    """Every file and folder below `root` (hidden ones included), files with their bytes."""
    return {str(p.relative_to(root)): p.read_bytes() if p.is_file() else None
            for p in sorted(root.rglob("*"))}


def _annotate_cli(capture, rig_path, out, *options, env=None):
    return subprocess.run([*CLI, "annotate", str(capture), "--rig", str(rig_path), "-o",
                           str(out), "--json", *options], capture_output=True, text=True,
                          timeout=300, env=env)


def test_dask_local_cluster_gives_the_pools_data_set(reference, tmp_path):
    capture, rig_path, pool_tree = reference
    env = {**os.environ, "TRANSPEC3D_SCHEDULER": "dask-local:2"}  # the option's variable
    run = _annotate_cli(capture, rig_path, tmp_path / "dask", env=env)
    assert run.returncode == 0, run.stderr
    placement = json.loads(run.stdout)["placement"]
    assert placement["scheduler"].startswith("tcp://127.0.0.1:")
    assert placement["dashboard"].startswith("http://127.0.0.1:")
    assert sum(placement["tasks_per_worker"].values()) == SCENES
    assert all(worker.startswith("tcp://") for worker in placement["tasks_per_worker"])
    assert _tree(tmp_path / "dask") == pool_tree


def test_a_worker_killed_mid_scene_loses_nothing(reference, tmp_path, monkeypatch):
    """The worker running scene_003 leaves a half-written folder and dies (SIGKILL); Dask
    runs the scene again on another worker and the data set equals the pool's."""
    capture, rig_path, pool_tree = reference
    marker = tmp_path / "died"
    dataset = tmp_path / "dask"
    on_worker = _dask._on_worker

    def dying_once(task, job):
        if job.scene_id == "scene_003" and not marker.exists():
            marker.write_text(str(os.getpid()))
            partial = task.out / "scenes" / f".partial-{job.scene_id}-{os.getpid()}"
            partial.mkdir()
            (partial / "disp0GT.pfm").write_bytes(b"Pf\n")
            os.kill(os.getpid(), signal.SIGKILL)
        return on_worker(task, job)

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers cannot import us
    monkeypatch.setattr(_dask, "_on_worker", dying_once)
    try:
        result = annotate_capture(capture, rig_path, dataset, scheduler="dask-local:2")
    finally:
        cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    assert marker.exists() and int(marker.read_text()) != os.getpid()
    assert result.annotated == [f"scene_{i:03d}" for i in range(SCENES)]
    assert _tree(dataset) == pool_tree


def _kernel_threads(_job) -> tuple:
    """The threads numba's parallel loops, TMRP and OpenCV would use on the calling thread."""
    import cv2
    import numba

    from transpec3d.raster.tmrp import _thread_count

    return numba.get_num_threads(), _thread_count(), cv2.getNumThreads()


def test_a_dask_tasks_kernels_run_on_its_one_thread():
    """Dask's convention (a worker's threads are its cores); in this process, all cores."""
    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers cannot import us
    try:
        on_dask = list(_pool.run_tasks(_kernel_threads, [0, 1], 1, preload="builtins",
                                       scheduler="dask-local:1"))
    finally:
        cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    assert on_dask == [(1, 1, 1)] * 2
    cores = len(os.sched_getaffinity(0))
    assert _kernel_threads(None) == (cores, cores, cores)


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _wait_for_workers(address: str, count: int, timeout: float) -> None:
    from distributed import Client

    with Client(address, timeout=timeout) as client:
        client.wait_for_workers(count, timeout=timeout)


@pytest.fixture(scope="module")
def dask_processes():
    """A real `dask scheduler` and two `dask worker` processes on 127.0.0.1: its address."""
    address = f"tcp://127.0.0.1:{_free_port()}"
    dask = [sys.executable, "-m", "dask"]
    processes = []
    try:
        processes.append(subprocess.Popen(
            [*dask, "scheduler", "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1],
             "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        for _ in range(2):
            processes.append(subprocess.Popen(
                [*dask, "worker", address, "--nthreads", "1", "--no-dashboard",
                 "--death-timeout", "60"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        _wait_for_workers(address, 2, timeout=600)
        yield address
    finally:
        for process in reversed(processes):
            process.terminate()
        for process in reversed(processes):
            try:
                process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()


def test_scheduler_and_workers_started_as_processes(reference, dask_processes, tmp_path):
    capture, rig_path, pool_tree = reference
    run = _annotate_cli(capture, rig_path, tmp_path / "dask", "--scheduler", dask_processes)
    assert run.returncode == 0, run.stderr
    placement = json.loads(run.stdout)["placement"]
    assert placement["scheduler"] == dask_processes
    assert len(placement["tasks_per_worker"]) == 2
    assert _tree(tmp_path / "dask") == pool_tree


def test_a_capture_the_workers_cannot_see_is_refused(reference, dask_processes, tmp_path):
    """The client runs in a mount namespace of its own, the capture copied onto a tmpfs there
    that the workers (outside it) do not see: one line naming the capture and a worker."""
    capture, rig_path, _ = reference
    if subprocess.run(["unshare", "--mount", "true"], capture_output=True).returncode != 0:
        pytest.skip("cannot make a mount namespace here (needs root and unshare)")
    private = tmp_path / "private"
    private.mkdir()
    script = 'mount -t tmpfs tmpfs "$1" && cp -r "$2" "$1/capture" && shift 2 && exec "$@"'
    run = subprocess.run(
        ["unshare", "--mount", "--propagation", "private", "sh", "-c", script, "sh",
         str(private), str(capture), *CLI, "annotate", str(private / "capture"), "--rig",
         str(rig_path), "-o", str(private / "dataset"), "--scheduler", dask_processes],
        capture_output=True, text=True, timeout=300)
    assert run.returncode == 2
    [line] = run.stderr.strip().splitlines()
    assert line.startswith(f"transpec3d: error: {private / 'capture'}: not found on the Dask "
                           f"worker tcp://127.0.0.1:")
    assert line.endswith(f" of {dask_processes}; the workers need a file system shared with "
                         "this machine, under the same paths")
    assert list(private.iterdir()) == []  # the tmpfs went with the namespace


def test_an_unreachable_scheduler_is_refused_quickly(reference, tmp_path, monkeypatch):
    capture, rig_path, _ = reference
    monkeypatch.setattr(_pool, "CONNECT_TIMEOUT_S", 1)
    address = f"tcp://127.0.0.1:{_free_port()}"
    start = time.perf_counter()
    with pytest.raises(ParameterError, match="cannot reach the Dask scheduler at tcp://127"):
        annotate_capture(capture, rig_path, tmp_path / "dask", scheduler=address)
    assert time.perf_counter() - start < 15 and not (tmp_path / "dask").exists()


def test_scheduler_and_workers_together_are_refused(reference, tmp_path):
    capture, rig_path, _ = reference
    run = _annotate_cli(capture, rig_path, tmp_path / "dask", "--scheduler", "dask-local:2",
                        "--workers", "2")
    assert run.returncode == 2 and not (tmp_path / "dask").exists()
    assert run.stderr.strip().splitlines() == [
        "transpec3d: error: --workers: does not go with the Dask scheduler dask-local:2 (its "
        "workers are the scheduler's)"]


_WITHOUT_DASK = """
import sys
for name in ("dask", "distributed"):
    sys.modules[name] = None  # import dask, import distributed: ImportError
from transpec3d.cli import main
sys.exit(main(sys.argv[1:]))
"""

_DEFAULT_RUN_IMPORTS = """
import sys
from transpec3d.cli import main
status = main(sys.argv[1:])
print(sorted(name for name in sys.modules if name.split(".")[0] in ("dask", "distributed")))
sys.exit(status)
"""


def test_without_dask_the_scheduler_is_one_line_and_the_default_never_imports_it(
        reference, tmp_path):
    capture, rig_path, pool_tree = reference
    arguments = ["annotate", str(capture), "--rig", str(rig_path), "-o", str(tmp_path / "d")]
    run = subprocess.run([sys.executable, "-c", _WITHOUT_DASK, *arguments, "--scheduler",
                          "dask-local:2"], capture_output=True, text=True, timeout=600)
    assert run.returncode == 2 and not (tmp_path / "d").exists()
    assert run.stderr.strip().splitlines() == [
        "transpec3d: error: --scheduler: dask-local:2 needs Dask: pip install "
        "'transpec3d[cluster]'"]
    run = subprocess.run([sys.executable, "-c", _DEFAULT_RUN_IMPORTS, *arguments, "-q",
                          "--workers", "2"], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "[]"
    assert _tree(tmp_path / "d") == pool_tree


def test_simulate_on_a_dask_local_cluster_writes_the_same_capture(tmp_path):
    from transpec3d.pipeline.simulate import SimulateParams, simulate_capture

    params = {"scenes": 3, "lightings": 1, "scale": 0.1, "seed": 5}
    local = simulate_capture(tmp_path / "local", SimulateParams(**params))
    dask = simulate_capture(tmp_path / "dask", SimulateParams(**params, scheduler="dask-local:2"))
    assert dask.counts == local.counts and list(dask.counts) == ["scene_000", "scene_001",
                                                                 "scene_002"]
    assert sum(dask.placement.tasks_per_worker.values()) == 3
    assert all(worker.startswith("tcp://") for worker in dask.placement.tasks_per_worker)
    assert _tree(tmp_path / "dask") == _tree(tmp_path / "local")


# --- evaluate and export: one task per data-set scene ---------------------------------------

#: Timings and the creation time: the only parts of results.json that differ between runs.
_TIMED = ("created", "seconds")


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """A random-dot data set of more scenes than get previews (evaluate.PREVIEW_SCENES)."""
    from transpec3d.pipeline.evaluate import PREVIEW_SCENES
    from transpec3d.sim.randomdot import write_random_dot_dataset

    root = tmp_path_factory.mktemp("cluster_dataset") / "dataset"
    write_random_dot_dataset(root, n_scenes=PREVIEW_SCENES + 2, size=(168, 130), lightings=2,
                             seed=3)
    return root


def _untimed(results_json: Path) -> dict:
    results = json.loads(results_json.read_text(encoding="utf-8"))
    for image in results["images"]:
        del image["seconds"]
    return {key: value for key, value in results.items() if key not in _TIMED}


def test_evaluate_on_a_dask_local_cluster_scores_as_the_local_run(dataset, tmp_path):
    from transpec3d.pipeline.evaluate import EvaluateParams, evaluate_dataset

    params = EvaluateParams(method="sgbm")
    local = evaluate_dataset(dataset, params, out=tmp_path / "local")
    dask = evaluate_dataset(dataset, params, out=tmp_path / "dask", scheduler="dask-local:2")
    assert sum(dask["placement"].tasks_per_worker.values()) == len(dask["images"]) // 2 == 14
    assert all(worker.startswith("tcp://") for worker in dask["placement"].tasks_per_worker)
    assert list(local["placement"].tasks_per_worker) == [f"pid {os.getpid()}"]
    assert _untimed(tmp_path / "dask" / "results.json") == _untimed(
        tmp_path / "local" / "results.json")
    local_tree, dask_tree = _tree(tmp_path / "local"), _tree(tmp_path / "dask")
    del local_tree["results.json"], dask_tree["results.json"]
    assert dask_tree == local_tree  # results.csv and the previews of the first 12 scenes
    assert len([name for name in dask_tree if name.endswith("_disp.png")]) == 12


def test_evaluate_loses_nothing_when_a_worker_dies_mid_scene(dataset, tmp_path, monkeypatch):
    """The worker scoring scene_003 leaves a half-written preview and dies (SIGKILL); Dask
    scores the scene again elsewhere, its preview is written again and counted once."""
    from transpec3d.pipeline.evaluate import EvaluateParams, evaluate_dataset

    marker = tmp_path / "died"
    on_worker = _dask._on_worker

    def dying_once(task, job):
        _, entry, _ = job
        if entry.id == "scene_003" and not marker.exists():
            marker.write_text(str(os.getpid()))
            (task.previews / f"{entry.id}_{entry.lightings[0]:02d}_disp.png").write_bytes(
                b"\x89PNG")
            os.kill(os.getpid(), signal.SIGKILL)
        return on_worker(task, job)

    params = EvaluateParams(method="bm")
    evaluate_dataset(dataset, params, out=tmp_path / "local")
    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers cannot import us
    monkeypatch.setattr(_dask, "_on_worker", dying_once)
    try:
        dask = evaluate_dataset(dataset, params, out=tmp_path / "dask",
                                scheduler="dask-local:2")
    finally:
        cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    assert marker.exists() and int(marker.read_text()) != os.getpid()
    assert sum(dask["placement"].tasks_per_worker.values()) == 14
    assert _untimed(tmp_path / "dask" / "results.json") == _untimed(
        tmp_path / "local" / "results.json")
    local_tree, dask_tree = _tree(tmp_path / "local"), _tree(tmp_path / "dask")
    del local_tree["results.json"], dask_tree["results.json"]
    assert dask_tree == local_tree


def test_export_on_a_dask_local_cluster_writes_the_local_export(dataset, tmp_path):
    """KITTI: every scene's files go into the four shared folders; through the command and
    TRANSPEC3D_SCHEDULER, the summary naming the workers."""
    from transpec3d.pipeline.export import export_dataset

    export_dataset(dataset, tmp_path / "local", "kitti")
    env = {**os.environ, "TRANSPEC3D_SCHEDULER": "dask-local:2"}
    run = subprocess.run([*CLI, "export", str(dataset), str(tmp_path / "dask"), "--layout",
                          "kitti", "--json"], capture_output=True, text=True, timeout=300,
                         env=env)
    assert run.returncode == 0, run.stderr
    summary = json.loads(run.stdout)
    assert summary["written"] == sum(summary["placement"]["tasks_per_worker"].values()) == 14
    assert summary["placement"]["dashboard"].startswith("http://127.0.0.1:")
    assert _tree(tmp_path / "dask") == _tree(tmp_path / "local")


def test_a_scheduler_for_a_pair_is_refused(dataset, tmp_path):
    gt = dataset / "scenes" / "scene_000" / "disp0GT.pfm"
    run = subprocess.run([*CLI, "evaluate", "--gt", str(gt), "--pred", str(gt), "--scheduler",
                          "dask-local:2"], capture_output=True, text=True, timeout=600)
    assert run.returncode == 2
    assert run.stderr.strip().splitlines() == [
        "transpec3d: error: --scheduler: only the scenes of a DATASET scored with --protocol "
        "transpec3d run on a cluster, not a --gt/--pred pair or another protocol"]
    env = {**os.environ, "TRANSPEC3D_SCHEDULER": "dask-local:2"}  # applies to data sets only
    run = subprocess.run([*CLI, "evaluate", "--gt", str(gt), "--pred", str(gt), "--json"],
                         capture_output=True, text=True, timeout=600, env=env)
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout)["metrics"]["mae"] == 0


def test_the_dask_local_dashboard_shows_the_work():
    """bokeh (in the cluster extra) is installed: the dashboard serves its pages."""
    import urllib.request

    with _dask.local_cluster(1) as client:
        link = _dask._dashboard(client)
        assert link is not None and link.endswith("/status")
        with urllib.request.urlopen(link, timeout=60) as page:
            assert page.status == 200 and "bokeh" in page.read().decode().lower()
