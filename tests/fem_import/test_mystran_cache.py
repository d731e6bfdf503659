"""The MYSTRAN result cache shared by several processes (fem_import/mystran.py, module docstring).

Two processes asking for the same deck at the same time must both get complete results: one runs MYSTRAN, the
other waits on the deck's lock and reuses the finished folder. The reference values are the hand-written
spring-chain flexibility of ``test_readers_mystran.py`` (u2 = 1/k1 under a unit load on SPOINT 2).
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from activemirror.fem_import.deck import deck_text

pytestmark = pytest.mark.mystran

K1, K2, M2 = 1000.0, 250.0, 2.0


def _spring_deck() -> str:
    from activemirror.fem_import._pynastran import new_bdf

    bulk = new_bdf()
    bulk.add_spoint([1, 2, 3])
    bulk.add_celas2(11, K1, [1, 2], c1=0, c2=0)
    bulk.add_celas2(12, K2, [2, 3], c1=0, c2=0)
    bulk.add_cmass2(21, M2, [2, None], c1=1, c2=None)
    bulk.add_spc1(1, "0", [1])
    bulk.add_sload(1, [2], [1.0])
    bulk.add_param("GRIDSEQ", ["GRID"])
    return deck_text(bulk, sol=101, case_control=["SPC = 1", "DISP(PLOT) = ALL", "LOAD = 1"])


_SOLVE_SCRIPT = """
import json, sys
from pathlib import Path
from activemirror.fem_import.mystran import run_mystran
from activemirror.fem_import.op2 import read_op2_static
run = run_mystran(Path(sys.argv[1]).read_text(), name="lock_check", cache_dir=Path(sys.argv[2]))
u = read_op2_static(run.op2).displacements[0, :, 0]
print(json.dumps({"from_cache": run.from_cache, "folder": str(run.folder), "u": u.tolist()}))
"""


def test_two_processes_on_one_deck_share_one_run(tmp_path, mystran_exe):
    deck = tmp_path / "deck.dat"
    deck.write_text(_spring_deck())
    cache = tmp_path / "cache"
    procs = [subprocess.Popen([sys.executable, "-c", _SOLVE_SCRIPT, str(deck), str(cache)], stdout=subprocess.PIPE,
                              text=True) for _ in range(2)]
    results = [json.loads(p.communicate(timeout=300)[0].strip().splitlines()[-1]) for p in procs]
    assert all(p.returncode == 0 for p in procs)
    assert sorted(r["from_cache"] for r in results) == [False, True], "one process ran MYSTRAN, one reused it"
    assert results[0]["folder"] == results[1]["folder"]
    for r in results:  # SPOINTs 1, 2, 3 under a unit load on SPOINT 2: 0, 1/k1, 1/k1 (k2 carries nothing)
        np.testing.assert_allclose(r["u"], [0.0, 1 / K1, 1 / K1], rtol=1e-6, atol=1e-15)
    assert not list(cache.glob("mystran/*/activemirror-run.done.tmp"))
