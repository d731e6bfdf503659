"""``activemirror.identification`` depends on numpy and scipy only (architecture.md, "Boundaries")."""

import subprocess
import sys


def test_importing_the_package_loads_no_other_stage_or_heavy_dependency(tmp_path):
    code = (
        "import sys, activemirror.identification\n"
        "bad = [m for m in ('h5py', 'pyNastran', 'exudyn', 'matplotlib', 'tqdm', 'activemirror.control',\n"
        "       'activemirror.studies', 'activemirror.fem_import', 'activemirror.identification.cli')\n"
        "       if m in sys.modules]\n"
        "print(','.join(bad))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == ""
