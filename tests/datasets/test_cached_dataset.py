"""``cached_dataset``: a data set reused when its manifest header and sha256 match, generated once when
several processes ask for one directory at the same time."""

from __future__ import annotations

import json
import subprocess
import sys
import time

from filelock import FileLock

from servopneu.datasets import cached_dataset

CHILD = """
import json, os, sys, time
from servopneu.datasets import cached_dataset
print("ready", flush=True)
while not os.path.exists(sys.argv[2]):  # both children go at once
    time.sleep(0.01)
m = cached_dataset("paper", sys.argv[1], ["presliding"], seed=3, quick=True)
print(json.dumps({"generated": m.elapsed is not None, "files": [f.sha256 for f in m.files], "problems": m.verify()}))
"""


def test_two_processes_asking_at_once_generate_it_once(tmp_path):
    directory, go = tmp_path / "set", tmp_path / "go"
    children = [subprocess.Popen([sys.executable, "-c", CHILD, str(directory), str(go)], stdout=subprocess.PIPE,
                                 text=True) for _ in range(2)]
    for child in children:
        assert child.stdout.readline().strip() == "ready"
    # both go at once, and wait at the data set's lock while it is held here: without the lock in
    # cached_dataset both would find no manifest and write the directory at the same time
    with FileLock(f"{directory}.lock"):
        go.touch()
        time.sleep(0.5)
    results = []
    for child in children:
        out, _ = child.communicate(timeout=600)
        assert child.returncode == 0
        results.append(json.loads(out.strip().splitlines()[-1]))
    assert sorted(r["generated"] for r in results) == [False, True]
    assert results[0]["files"] == results[1]["files"] and results[0]["problems"] == []


def test_other_settings_in_the_same_directory_are_generated_again(tmp_path):
    first = cached_dataset("paper", tmp_path, ["presliding"], seed=3, quick=True)
    assert first.elapsed is not None
    assert cached_dataset("paper", tmp_path, ["presliding"], seed=3, quick=True).elapsed is None
    other = cached_dataset("paper", tmp_path, ["presliding"], seed=4, quick=True)
    assert other.elapsed is not None and other.seed == 4
    assert [f.sha256 for f in other.files] != [f.sha256 for f in first.files]  # the other seed's noise
    assert other.verify() == []
