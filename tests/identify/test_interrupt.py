"""Ctrl-C: one line saying what was left, exit status 130, no traceback (from the command or its workers).

The terminal sends SIGINT to the whole foreground process group: here the command runs in its own
session and the signal goes to its group, local worker processes included.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest

from servopneu.datasets import default_dataset
from servopneu.plant import Bundle


@pytest.mark.skipif(not hasattr(os, "killpg"), reason="process groups (POSIX)")
def test_ctrl_c_during_a_friction_fit_leaves_the_bundle_and_says_so(tmp_path):
    manifest = default_dataset()
    logs = [str(p) for p in manifest.paths("motion") + manifest.paths("presliding")]
    bundle = Bundle.paper().save(tmp_path / "bundle.json")
    before = bundle.read_bytes()
    proc = subprocess.Popen([sys.executable, "-m", "servopneu.identify", "friction", *logs, "-o", str(bundle),
                             "--jobs", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    progress = []
    try:
        for line in proc.stderr:    # wait until the fit is under way, its worker pool open
            progress.append(line)
            if "sigma1 start" in line:
                break
        assert progress and "sigma1 start" in progress[-1], "".join(progress)
        os.killpg(proc.pid, signal.SIGINT)
        _, rest = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130
    assert rest.splitlines()[-1] == f"identify: interrupted; {bundle} unchanged"
    assert "Traceback" not in rest and "KeyboardInterrupt" not in rest, rest
    assert all(line.startswith("friction: ") for line in rest.splitlines()[:-1]), rest
    assert bundle.read_bytes() == before
