"""``activemirror.identification`` depends on numpy and scipy only (architecture.md, "Boundaries")."""

import subprocess
import sys

FORBIDDEN = ("h5py", "pyNastran", "exudyn", "matplotlib", "tqdm", "activemirror.control", "activemirror.studies",
             "activemirror.fem_import", "activemirror.studies.identify.cli", "activemirror.studies.identify.workflow")


def test_importing_the_package_loads_no_other_stage_or_heavy_dependency(tmp_path):
    code = (f"import sys, activemirror.identification\n"
            f"print(','.join(m for m in {FORBIDDEN!r} if m in sys.modules))\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == ""
