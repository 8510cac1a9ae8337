"""The console script's process: one BLAS thread for every command, an exit that skips the
interpreter's teardown but keeps what an exit must do, and what a short command loads."""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np

from transpec3d.cli._output import emit
from transpec3d.io.ply import write_ply


def _run(code: str, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, timeout=60, **kwargs)


def test_every_command_sets_one_blas_thread_before_numpy_loads():
    environment = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    done = _run("""
        import os, sys
        from transpec3d.cli import main
        loaded_before = "numpy" in sys.modules
        status = main(["--version"])
        print(loaded_before, status, os.environ.get("OPENBLAS_NUM_THREADS"))
    """, env=environment)
    assert done.stdout.splitlines()[-1] == "False 0 1", done.stderr


def test_a_blas_thread_count_set_by_the_user_is_kept():
    done = _run("""
        import os
        from transpec3d.cli import main
        main(["--version"])
        print(os.environ["OPENBLAS_NUM_THREADS"])
    """, env={**os.environ, "OPENBLAS_NUM_THREADS": "2"})
    assert done.stdout.splitlines()[-1] == "2", done.stderr


def test_the_exit_joins_threads_runs_atexit_flushes_and_keeps_the_status():
    done = _run("""
        import atexit, concurrent.futures, sys, threading, time
        from transpec3d.cli import _exit_without_teardown

        def late():
            time.sleep(0.2)
            print("thread done")

        threading.Thread(target=late).start()
        concurrent.futures.ThreadPoolExecutor(1).submit(time.sleep, 0)  # never shut down
        atexit.register(print, "atexit ran")
        print("summary", end="")  # buffered: stdout is a pipe
        sys.stderr.write("warning\\n")
        _exit_without_teardown(3)
        print("never printed")
    """)
    assert done.returncode == 3
    assert done.stdout == "summarythread done\natexit ran\n"
    assert done.stderr == "warning\n"


def test_the_console_script_exits_with_the_command_status(tmp_path):
    done = _run("""
        import sys
        sys.argv[1:] = ["project", "missing.ply", "-W", "4", "-H", "3", "-o", "out.pfm"]
        from transpec3d.cli import entry_point
        entry_point()
    """, cwd=tmp_path)
    assert done.returncode == 2
    assert done.stdout == ""
    assert done.stderr.startswith("transpec3d: error: missing.ply: ")
    assert len(done.stderr.splitlines()) == 1
    assert not (tmp_path / "out.pfm").exists()


def test_project_loads_no_library_it_does_not_use(tmp_path):
    write_ply(tmp_path / "cloud.ply", {"x": np.array([0.0, 3, 0, 3]), "y": np.array([0.0, 0, 3, 3]),
                                       "z": np.ones(4), "raster_x": np.array([0, 1, 0, 1]),
                                       "raster_y": np.array([0, 0, 1, 1])})
    heavy = ("numba", "scipy", "cv2", "matplotlib", "yaml", "rich", "PIL")
    done = _run(f"""
        import sys
        from transpec3d.cli import main
        status = main(["project", "cloud.ply", "-W", "4", "-H", "4", "-o", "out.png", "--json"])
        print(status, sorted(m for m in {heavy!r} if m in sys.modules))
    """, cwd=tmp_path)
    summary, last = done.stdout.splitlines()
    assert json.loads(summary)["valid_fraction"] == 1.0
    assert last == "0 []", done.stderr


def test_the_text_lines_of_a_summary_are_made_only_to_be_printed(capsys):
    made = []

    def lines():
        made.append("made")
        yield "text"

    emit({"a": 1}, lines(), json_mode=True, quiet=False)
    emit({"a": 1}, lines(), json_mode=False, quiet=True)
    assert made == [] and capsys.readouterr().out == '{"a": 1}\n'
    emit({"a": 1}, lines(), json_mode=False, quiet=False)
    assert made == ["made"] and capsys.readouterr().out == "text\n"
