"""Worker processes end with their parent (issue 25, item 12): SIGKILL of ``paper``'s main
process left its background worker (and so multiprocessing's resource tracker) running for minutes."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/status") as fh:
            return not any(ln.startswith("State:") and "Z" in ln.split()[1] for ln in fh)   # a zombie is gone
    except FileNotFoundError:
        return False


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux") or (os.cpu_count() or 1) < 2,
                    reason="needs /proc and two cores (paper's background process)")
def test_paper_background_worker_exits_when_the_main_process_is_killed(tmp_path):
    script = tmp_path / "job.py"
    script.write_text(textwrap.dedent("""
        import os, time
        from fnnsmc_cg.report import paper

        def main():
            with paper._background() as pool:
                print(pool.submit(os.getpid).result(), flush=True)     # the worker's pid
                pool.submit(time.sleep, 120)                            # a long job, like the checks
                time.sleep(120)

        if __name__ == "__main__":
            main()
        """))
    proc = subprocess.Popen([sys.executable, str(script)], env=dict(os.environ, PYTHONPATH=str(ROOT)),
                            stdout=subprocess.PIPE, text=True)
    try:
        worker = int(proc.stdout.readline())
        assert worker != proc.pid and _alive(worker)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
        t_end = time.monotonic() + 10
        while _alive(worker) and time.monotonic() < t_end:
            time.sleep(0.1)
        gone = not _alive(worker)
    finally:
        if proc.poll() is None:
            proc.kill()
        try:
            if _alive(worker):
                os.kill(worker, signal.SIGKILL)       # the test's own leftover, by its pid
        except (NameError, ProcessLookupError):
            pass
    assert gone, "the worker outlived its killed parent"
