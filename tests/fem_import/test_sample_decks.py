"""The user-style sample decks (``activemirror.fem_import.sample_decks``) and their shipped copies.

Checked: the files under ``examples/`` are what the module writes; the deck written in CP/CD frames
(rectangular, cylindrical, spherical) describes the same grids as the one written in basic (positions
compared in basic); MYSTRAN solves both writings of both decks, and the SOL 103 frequencies and the SOL 101
actuator flexibility K̄⁻¹ of the two writings agree to MYSTRAN's single-precision output (the same structure
in basic frames is the reference); K̄⁻¹ is symmetric (Maxwell–Betti) and positive definite.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from activemirror.fem_import.actuators import read_component_map
from activemirror.fem_import.sample_decks import FRAMES, SAMPLES, sample_deck, write_sample
from activemirror.fem_import.solve import grid_frames, model_geometry, read_bulk, solve_deck

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
#: Relative agreement of MYSTRAN's OP2 output between the two writings (eigenvalues and displacements are
#: stored in float32: 6e-8; the 8-character MPC coefficients of the rewritten deck: 1e-7 each).
OP2_RTOL = 2e-6


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_shipped_examples_are_what_the_module_writes(name):
    sample = sample_deck(name)
    assert (EXAMPLES / name / "deck.bdf").read_text() == sample.deck
    assert (EXAMPLES / name / "components.yaml").read_text() == sample.components


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """Both writings of both decks on disk: ``{(name, frames): (deck path, components path)}``."""
    root = tmp_path_factory.mktemp("samples")
    return {(n, f): write_sample(sample_deck(n, f), root / f"{n}-{f}") for n in SAMPLES for f in FRAMES}


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_local_frames_describe_the_same_grids(written, name):
    basic = read_bulk(written[name, "basic"][0])
    local = read_bulk(written[name, "local"][0])
    ids_b, xyz_b, rot_b = grid_frames(basic)
    ids_l, xyz_l, rot_l = grid_frames(local)
    assert np.array_equal(ids_b, ids_l)
    assert np.abs(xyz_b - xyz_l).max() < 1e-12  # 16-character GRID fields: about 15 digits
    assert np.allclose(rot_b, np.eye(3))
    kinds = {local.coords[cid].Type for cid in local.coords if cid}
    assert kinds == {"R", "C", "S"}
    # every CD rotation is orthonormal and most grids are not in basic axes
    assert np.abs(np.einsum("gji,gjk->gik", rot_l, rot_l) - np.eye(3)).max() < 1e-12
    assert np.mean(np.abs(rot_l - np.eye(3)).max(axis=(1, 2)) > 1e-3) > 0.5


#: MYSTRAN's own SOL 103 (its Lanczos at the default shift) on the free-free spacecraft, whose flat shells have
#: drilling rotations at MPC grids with neither stiffness nor mass, differs between the two writings by up to
#: 1.5e-5; the import's Sturm-checked route agrees there to 2e-9 (tests/user_models/test_free_spacecraft.py).
OWN_SOL103 = sorted(n for n in SAMPLES if n != "free-spacecraft")


@pytest.mark.mystran
@pytest.mark.parametrize("name", OWN_SOL103)
def test_modes_agree_between_basic_and_local_frames(written, name, mystran_exe):
    fe = {f: solve_deck(written[name, f][0], sol=103, n_modes=20) for f in FRAMES}
    f_b, f_l = fe["basic"].modes.frequencies_hz, fe["local"].modes.frequencies_hz
    elastic = f_b > 1.0  # the free-free deck's six rigid-body modes come out at round-off
    assert elastic.sum() == (20 if sample_deck(name).clamped else 14)
    assert np.abs(f_l[elastic] / f_b[elastic] - 1.0).max() < OP2_RTOL
    # mode shapes rotated to basic: the same fields (up to sign) in both writings, for the modes apart from
    # their neighbours (a near-double pair may rotate within its plane)
    gap = np.minimum(np.diff(f_b, prepend=0.0), np.diff(f_b, append=np.inf)) / f_b
    for k in np.flatnonzero(elastic & (gap > 1e-4)):
        a = fe["basic"].modes.grid_shapes[k, :, :3].ravel()
        b = fe["local"].modes.grid_shapes[k, :, :3].ravel()
        assert abs(abs(a @ b) / (np.linalg.norm(a) * np.linalg.norm(b)) - 1.0) < 1e-5


@pytest.mark.mystran
def test_flexibility_agrees_between_basic_and_local_frames(written, mystran_exe):
    flex = {f: solve_deck(written["segmented-mirror", f][0], sol=101).actuator_flexibility() for f in FRAMES}
    fb, fl = flex["basic"], flex["local"]
    assert fb.shape == (22, 22)
    assert np.abs(fl - fb).max() < OP2_RTOL * np.abs(fb).max()
    assert np.abs(fb - fb.T).max() < 1e-6 * np.abs(fb).max()
    assert np.linalg.eigvalsh(0.5 * (fb + fb.T)).min() > 0.0


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_actuators_and_components_read_as_built(written, name):
    """The importer reads every actuator as the deck was built, in both writings: SPOINT, mirror grid (in the
    component marked ``mirror: true``, also for the hanging segment whose axes have a negative largest
    component), body grid, basic axis and group; the component map's grid ranges span ids that are not grids."""
    truth = sample_deck(name).actuators
    for frames in FRAMES:
        deck, comps = written[name, frames]
        geometry = model_geometry(read_bulk(deck), components=read_component_map(comps))
        act = geometry["actuators"]
        assert np.array_equal(act.spoint_ids, truth.spoint_ids)
        assert np.array_equal(act.mirror_grid_ids, truth.mirror_grid_ids)
        assert np.array_equal(act.body_grid_ids, truth.body_grid_ids)
        assert np.abs(act.axes - truth.axes).max() < 1e-12
        assert np.array_equal(act.group, truth.group)
        names = geometry["component_names"]
        owner = geometry["grid_component"][np.searchsorted(geometry["grid_ids"], act.mirror_grid_ids)]
        assert all(names[c] == truth.group_names[g] for c, g in zip(owner, truth.group, strict=True))
        assert np.all(geometry["grid_component"] >= 0)
    if name == "segmented-mirror":
        assert (truth.axes.max(axis=1) < np.abs(truth.axes).max(axis=1)).sum() == 7  # the hanging segment
