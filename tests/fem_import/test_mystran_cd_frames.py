"""CD-frame combinations MYSTRAN 18 gets wrong, on decks of two to nine grids, each written in basic and in
CD frames: a CONM2's inertia at a CD-frame grid (the deck writer rewrites it, an offset one is refused) and an
RBE3 across CD frames (the deck writer writes it as MPCs; the cases it cannot,
:func:`activemirror.fem_import.frames.mystran_cd_defects` names); the free spacecraft sample deck in its two
writings, and with its instrument RBE3 across CD frames.

The reference is the same model written in basic frames: the A-set K and M of the CD-frame writing, rotated to
basic with each grid's T (K_basic = T K_cd Tᵀ), must equal the basic writing's. Nastran's CONM2 (CID = 0) gives
its inertia in basic, the mass-matrix block carrying −I21, −I31, −I32 off the diagonal; an RBE3 whose weighted
components are all three translations is the same constraint in any CD frames.
"""

from __future__ import annotations

import numpy as np
import pytest

from activemirror.errors import UnsupportedCardError
from activemirror.fem_import.deck import deck_text
from activemirror.fem_import.frames import (
    mystran_cd_defects,
    mystran_conm2_inertia,
    mystran_rbe3_rewrites,
    rbe3_mpc_terms,
)
from activemirror.fem_import.mystran import run_mystran
from activemirror.fem_import.op2 import read_op2_static
from activemirror.fem_import.reduction.linalg import generalized_eigh
from activemirror.fem_import.reduction.nastran import a_set_matrices, read_deck
from activemirror.fem_import.results import POINT_GRID
from activemirror.fem_import.sample_decks import FRAMES as SAMPLE_FRAMES
from activemirror.fem_import.sample_decks import _rot, _Writer, sample_deck, write_sample
from activemirror.fem_import.solve import grid_frames, read_bulk

#: A general rotation (no axis kept) and a 90° turn about z (a signed permutation of the axes).
FRAMES = {"general": ("R", _rot("x", 25.0) @ _rot("y", -40.0) @ _rot("z", 70.0), (0.1, 0.2, 0.3)),
          "z90": ("R", _rot("z", 90.0), (0.0, 0.0, 0.0))}
#: The CONM2 card's I11, I21, I22, I31, I32, I33 [kg·m²].
INERTIA = [0.06, 0.01, 0.05, -0.02, 0.003, 0.04]
K_BUSH = [1.1e3, 2.3e3, 3.7e3, 41.0, 53.0, 67.0]


def _conm2(frames: str, frame: str) -> _Writer:
    """A CONM2 with inertia on grid 2 (CD 45 in the local writing), held by a CBUSH (basic axes) to grid 1."""
    w = _Writer(frames)
    w.frame(45, *FRAMES[frame])
    w.bulk.add_pbush(9, K_BUSH, [], [])
    w.grid(1, (0.0, 0.0, 0.0))
    w.grid(2, (0.5, 0.2, 0.4), cd=45)
    w.cbush(11, 9, 1, 2)
    w.bulk.add_conm2(21, 2, 8.0, cid=0, I=INERTIA)
    w.bulk.add_spc1(1, "123456", [1])
    return w


def _rbe3(frames: str, frame: str, ref_cd: int, ref_spring: bool = False) -> _Writer:
    """An 8 kg mass (isotropic inertia) on an RBE3 reference grid 5 over four grids, each on a CBUSH to ground
    (and, with ``ref_spring``, grid 5 on one too)."""
    w = _Writer(frames)
    w.frame(45, *FRAMES[frame])
    w.bulk.add_pbush(9, K_BUSH, [], [])
    for a, (x, y) in enumerate([(0.3, 0.3), (0.7, 0.35), (0.72, 0.8), (0.28, 0.75)], start=1):
        w.grid(a, (x, y, 0.2), cd=45)
        w.grid(10 + a, (x, y, 0.0))
        w.cbush(20 + a, 9, 10 + a, a)
    w.bulk.add_spc1(1, "123456", [11, 12, 13, 14])
    w.grid(5, (0.5, 0.55, 0.45), cd=ref_cd)
    w.bulk.add_conm2(21, 5, 8.0, cid=0, I=[0.06, 0.0, 0.06, 0.0, 0.0, 0.06])
    w.bulk.add_rbe3(31, 5, "123456", [1.0, 2.0], ["123", "123"], [[1, 3], [2, 4]])
    if ref_spring:
        w.grid(15, (0.5, 0.55, 0.6))
        w.cbush(25, 9, 15, 5)
        w.bulk.add_spc1(1, "123456", [15])
    return w


def _solve(w: _Writer, tmp_path, name: str):
    """A-set K, M rotated to basic, and the warnings of :func:`mystran_cd_defects` for the written deck."""
    deck = tmp_path / f"{name}.bdf"
    deck.write_text(w.text(name, ["SPC = 1"]))
    bulk, extra = read_deck(deck)
    fe = a_set_matrices(bulk, case_control=["SPC = 1"], extra_bulk=extra, name=name)
    t = np.zeros((fe.dofs.shape[0],) * 2)
    for gid in np.unique(fe.dofs[:, 0]):
        idx = np.flatnonzero(fe.dofs[:, 0] == gid)
        assert idx.size == 6
        t[np.ix_(idx[:3], idx[:3])] = t[np.ix_(idx[3:], idx[3:])] = w.rotation(int(gid))
    k, m = fe.stiffness.toarray(), fe.mass.toarray()
    ids, _, rot = grid_frames(read_bulk(deck))
    return t @ k @ t.T, t @ m @ t.T, mystran_cd_defects(read_bulk(deck), ids, rot)


def _flip(c):
    return 2.0 * np.diag(np.diag(c)) - c


def test_the_conm2_rewrite_undoes_mystrans_transform():
    """MYSTRAN's block for a card C at CD rotation T is flip(Tᵀ C T) (measured: the first run of the test below
    without the rewrite); the rewritten card C' gives Tᵀ flip(C) T, the tensor in the CD frame."""
    t = _Writer("local")
    t.frame(45, *FRAMES["general"])
    t.grid(2, (0.5, 0.2, 0.4), cd=45)
    rot = t.rotation(2)
    i11, i21, i22, i31, i32, i33 = INERTIA
    card = np.array([[i11, i21, i31], [i21, i22, i32], [i31, i32, i33]])
    c = mystran_conm2_inertia(INERTIA, rot)
    written = np.array([[c[0], c[1], c[3]], [c[1], c[2], c[4]], [c[3], c[4], c[5]]])
    assert np.abs(_flip(rot.T @ written @ rot) - rot.T @ _flip(card) @ rot).max() < 1e-15
    assert mystran_conm2_inertia(INERTIA, _rot("z", 90.0)) is None  # a signed permutation: nothing to change


@pytest.mark.mystran
@pytest.mark.parametrize("frame", sorted(FRAMES))
def test_conm2_inertia_at_a_rotated_cd_grid(tmp_path, mystran_exe, frame):
    """The CD-frame writing, whose CONM2 the deck writer rewrites for MYSTRAN, gives the basic A-set K and M."""
    k_b, m_b, _ = _solve(_conm2("basic", frame), tmp_path, f"conm2-basic-{frame}")
    i11, i21, i22, i31, i32, i33 = INERTIA
    card = np.array([[i11, i21, i31], [i21, i22, i32], [i31, i32, i33]])
    assert np.abs(m_b[3:, 3:] - _flip(card)).max() < 1e-12  # Nastran's sign convention, in basic
    k_l, m_l, warn_l = _solve(_conm2("local", frame), tmp_path, f"conm2-{frame}")
    assert np.abs(k_l - k_b).max() < 1e-9 * np.abs(k_b).max()
    assert np.abs(m_l - m_b).max() < 1e-9 * np.abs(m_b).max()
    assert warn_l == []


@pytest.mark.mystran
@pytest.mark.parametrize("cd", [0, 45])
def test_conm2_inertia_in_a_cid_frame(tmp_path, mystran_exe, cd):
    """The inertia given in a rotated frame (CID = 45) at a grid in basic or in that frame: the deck writer writes
    it in basic for MYSTRAN, and the A-set equals the basic writing's (without the rewrite MYSTRAN's block missed
    it in the grid-in-basic case by 4e-3 of the largest mass term)."""
    k_b, m_b, _ = _solve(_conm2("basic", "general"), tmp_path, "cid-basic")
    w = _conm2("local", "general")
    w.bulk.nodes[2].cd = w.cd[2] = cd
    a = w.frames[45][1]
    i11, i21, i22, i31, i32, i33 = INERTIA
    c = _flip(a.T @ _flip(np.array([[i11, i21, i31], [i21, i22, i32], [i31, i32, i33]])) @ a)  # card in frame 45
    w.bulk.masses[21].cid = 45
    w.bulk.masses[21].I = [float(v) for v in (c[0, 0], c[1, 0], c[1, 1], c[2, 0], c[2, 1], c[2, 2])]
    k_l, m_l, _ = _solve(w, tmp_path, f"cid-{cd}")
    assert np.abs(k_l - k_b).max() < 1e-9 * np.abs(k_b).max()
    assert np.abs(m_l[:3] - m_b[:3]).max() < 1e-9 * np.abs(m_b).max()
    # the card as written (8-character fields) is the reference: its tensor turned from frame 45 into basic
    i11, i21, i22, i31, i32, i33 = read_bulk(tmp_path / f"cid-{cd}.bdf").masses[21].I
    read = np.array([[i11, i21, i31], [i21, i22, i32], [i31, i32, i33]])
    assert np.abs(m_l[3:, 3:] - a @ _flip(read) @ a.T).max() < 1e-9 * np.abs(read).max()
    assert np.abs(m_l[3:, 3:] - m_b[3:, 3:]).max() < 1e-4 * np.abs(read).max()  # 8-character rounding only


def test_an_offset_conm2_at_a_rotated_cd_grid_is_refused(tmp_path):
    """An offset along basic x at a generally rotated CD grid is an offset in three CD axes, which MYSTRAN gets
    wrong (the A-set mass missed the basic writing's by 1e-2 of its largest term)."""
    w = _conm2("local", "general")
    w.bulk.masses[21].X = [0.1, 0.0, 0.0]
    deck = tmp_path / "offset.bdf"
    deck.write_text(w.text("offset", ["SPC = 1"]))
    bulk, _ = read_deck(deck)
    with pytest.raises(UnsupportedCardError, match=r"CONM2 21 has an offset \[0.1, 0.0, 0.0\] at grid 2, whose CD frame 45"):
        deck_text(bulk, sol=101, case_control=["SPC = 1"])


def _rbe3_variant(w: _Writer, refc: str, comps: str) -> _Writer:
    """``w`` with RBE3 31's reference components ``refc`` and the first group's weighted components ``comps``."""
    del w.bulk.rigid_elements[31]
    w.bulk.add_rbe3(31, 5, refc, [1.0, 2.0], [comps, "123"], [[1, 3], [2, 4]])
    return w


@pytest.mark.mystran
@pytest.mark.parametrize("spring", [False, True])
def test_rbe3_reference_grid_in_another_cd_frame(tmp_path, mystran_exe, spring):
    """An RBE3 across CD frames, which MYSTRAN 18 gets wrong (its own RBE3 missed the A-set mass of the basic
    writing by 3.7 times its largest term for the 90° turn, 2.9 for the general rotation, and with a spring at the
    reference grid the stiffness by 0.65 resp. 0.41 of its largest term), is written as the MPC
    equations of its least-squares fit: the same A-set K and M as the basic writing (MYSTRAN's own RBE3 there),
    for weighted grids turned 90° about z or in a general rotation, and the reference grid in basic or in that
    frame, with no warning."""
    k_b, m_b, warn_b = _solve(_rbe3("basic", "general", 0, ref_spring=spring), tmp_path, f"rbe3-basic-{spring}")
    assert warn_b == [] and mystran_rbe3_rewrites(read_bulk(tmp_path / f"rbe3-basic-{spring}.bdf")) == {}
    for frame, ref_cd in (("z90", 0), ("general", 0), ("general", 45)):
        name = f"rbe3-{frame}-{ref_cd}-{spring}"
        k_l, m_l, warn_l = _solve(_rbe3("local", frame, ref_cd, ref_spring=spring), tmp_path, name)
        assert np.abs(k_l - k_b).max() < 1e-9 * np.abs(k_b).max()
        assert np.abs(m_l - m_b).max() < 1e-9 * np.abs(m_b).max()
        assert warn_l == []
        assert list(mystran_rbe3_rewrites(read_bulk(tmp_path / f"{name}.bdf"))) == ([] if ref_cd == 45 else [31])


@pytest.mark.mystran
def test_rbe3_across_cd_frames_statics_through_the_written_deck(tmp_path, mystran_exe):
    """SOL 101 through the deck writer (the RBE3 as MPCs, added to the Case Control by an MPCADD with the deck's
    own MPC set, two subcases): the displacements of a force and a moment at the reference grid, turned to basic,
    equal the basic writing's to the OP2's float32 precision."""
    out = {}
    for frames, frame in (("basic", "general"), ("local", "z90")):
        w = _rbe3(frames, frame, 0, ref_spring=True)
        w.grid(16, (0.5, 0.55, 0.8))  # on a bush to the clamped grid 15, held to it along x by the deck's MPC 7
        w.cbush(26, 9, 15, 16)
        w.bulk.add_mpc(7, [16, 15], ["1", "1"], [1.0, -1.0])
        deck = tmp_path / f"statics-{frames}.bdf"
        deck.write_text(w.text(f"statics-{frames}", ["SPC = 1", "MPC = 7"]))
        bulk = read_bulk(deck)
        case = ["SPC = 1", "MPC = 7", "DISP(PLOT) = ALL", "SUBCASE 1", "  LOAD = 81", "SUBCASE 2", "  LOAD = 82"]
        text = deck_text(bulk, sol=101, case_control=case,
                         extra_bulk=["FORCE,81,5,0,1.0,0.3,-0.5,0.8", "MOMENT,82,5,0,1.0,0.2,0.6,-0.4"])
        assert ("MPC = 9" in text) == (frames == "local")  # MPCADD 9 = sets 7 and 8 (the RBE3)
        result = read_op2_static(run_mystran(text, name=f"statics-{frames}").op2)
        ids, _, rot = grid_frames(bulk)
        u = result.displacements[:, result.point_types == POINT_GRID]
        out[frames] = np.concatenate([np.einsum("gij,ngj->ngi", rot, u[..., :3]),
                                      np.einsum("gij,ngj->ngi", rot, u[..., 3:])], axis=-1)
    assert np.abs(out["local"] - out["basic"]).max() < 1e-6 * np.abs(out["basic"]).max()


@pytest.mark.mystran
def test_rbe3s_mystran_gets_wrong_even_in_basic_keep_the_warning(tmp_path, mystran_exe):
    """Fewer than six reference components, or rotations among the weighted components: MYSTRAN 18's own RBE3
    differs from the least-squares fit (:func:`rbe3_mpc_terms`) even in basic axes, so the MPC writing would
    change the model; such an RBE3 across CD frames is left as it is and named in the warning."""
    for refc, comps in (("123", "123"), ("123456", "123456")):
        k_b, m_b, _ = _solve(_rbe3_variant(_rbe3("basic", "general", 0), refc, comps), tmp_path, f"v-{refc}-{comps}")
        w = _rbe3_variant(_rbe3("basic", "general", 0), refc, comps)
        deck = tmp_path / f"v-{refc}-{comps}.bdf"
        bulk = read_bulk(deck)
        for eq in rbe3_mpc_terms(bulk, bulk.rigid_elements[31]):
            w.bulk.add_mpc(8, [g for g, _, _ in eq], [str(c) for _, c, _ in eq], [a for _, _, a in eq])
        del w.bulk.rigid_elements[31]
        deck_m = tmp_path / f"vm-{refc}-{comps}.bdf"
        deck_m.write_text(w.text("as mpc", ["SPC = 1"]))
        bulk_m, extra = read_deck(deck_m)
        fe = a_set_matrices(bulk_m, case_control=["SPC = 1", "MPC = 8"], extra_bulk=extra, name=deck_m.stem)
        assert np.abs(fe.mass.toarray() - m_b).max() > 0.1 * np.abs(m_b).max()
        local = _rbe3_variant(_rbe3("local", "z90", 0), refc, comps)
        (tmp_path / "vl.bdf").write_text(local.text("vl", ["SPC = 1"]))
        bulk_l = read_bulk(tmp_path / "vl.bdf")
        assert mystran_rbe3_rewrites(bulk_l) == {}
        lines = mystran_cd_defects(bulk_l, *grid_frames(bulk_l)[::2])
        assert len(lines) == 1 and lines[0].startswith("RBE3 31: its grids [1, 2, 3, 4]")


def _free_a_set_frequencies(deck) -> np.ndarray:
    """Free-free frequencies [Hz] of a deck's MYSTRAN A-set (dense, massless DOFs condensed statically)."""
    bulk, extra = read_deck(deck)
    fe = a_set_matrices(bulk, case_control=["MPC = 2"], extra_bulk=extra, name=deck.stem).without_null_dofs()
    lam = generalized_eigh(fe.stiffness.toarray(), fe.mass.toarray())[0]
    return np.sqrt(np.abs(lam)) / (2.0 * np.pi)


@pytest.fixture(scope="module")
def spacecraft(tmp_path_factory):
    root = tmp_path_factory.mktemp("spacecraft")
    return {f: write_sample(sample_deck("free-spacecraft", f), root / f)[0] for f in SAMPLE_FRAMES}


def test_spacecraft_frames_are_clear_of_the_defects(spacecraft):
    """The shipped writing has bus, wing and instrument in CD frames and no RBE3 across CD frames; the
    instrument grid with the cylindrical bus CP frame as its CD frame has one, which the deck writer writes as
    MPCs (no warning)."""
    for frames in SAMPLE_FRAMES:
        bulk = read_bulk(spacecraft[frames])
        assert mystran_cd_defects(bulk, *grid_frames(bulk)[::2]) == []
        assert mystran_rbe3_rewrites(bulk) == {}
    bulk = read_bulk(spacecraft["local"])
    assert {bulk.nodes[g].cd for g in (100, 5000, 7001)} == {45}
    bulk.nodes[7001].cd, bulk.nodes[7001].cd_ref = 41, bulk.coords[41]
    ids, _, rot = grid_frames(bulk)
    assert mystran_cd_defects(bulk, ids, rot) == []
    assert [len(eqs) for eqs in mystran_rbe3_rewrites(bulk).values()] == [6]
    assert list(mystran_rbe3_rewrites(bulk)) == [7201]


@pytest.mark.mystran
def test_spacecraft_modes_agree_between_basic_and_cd_frames(spacecraft, mystran_exe):
    """The free spacecraft in basic and with bus, wing and instrument in a CD frame turned 90° about z: the same
    A-set frequencies to 1e-9 (the basic writing is the reference) in the import's default band, below 1 kHz."""
    f_b, f_l = (_free_a_set_frequencies(spacecraft[f]) for f in SAMPLE_FRAMES)
    # (AUTOSPC leaves the two writings different numbers of massless drilling rotations: infinite frequencies)
    assert f_b[6] > 1.0 > max(f_b[5], f_l[5])  # six rigid-body modes at round-off
    band = slice(6, int(np.searchsorted(f_b, 1000.0)))
    assert band.stop - band.start == 35
    assert np.abs(f_l[band] / f_b[band] - 1.0).max() < 1e-9


def _spacecraft_instrument_cd(deck, instrument_cd: int):
    """The spacecraft deck with its instrument grid (RBE3 reference grid, CONM2) given CD frame
    ``instrument_cd``; the A-set frequencies [Hz]."""
    bulk, extra = read_deck(deck)
    if instrument_cd:
        bulk.nodes[7001].cd, bulk.nodes[7001].cd_ref = instrument_cd, bulk.coords[instrument_cd]
    fe = a_set_matrices(bulk, case_control=["MPC = 2"], extra_bulk=extra, name=f"{deck.stem}-cd{instrument_cd}")
    fe = fe.without_null_dofs()
    lam = generalized_eigh(fe.stiffness.toarray(), fe.mass.toarray())[0]
    return np.sqrt(np.abs(lam)) / (2.0 * np.pi)


@pytest.mark.mystran
def test_spacecraft_instrument_rbe3_across_cd_frames(spacecraft, mystran_exe):
    """The instrument on its RBE3 (weighted grids, the bus's top corners, in the rotated CD frame 45), its grid
    in the cylindrical frame 41: the RBE3 written as MPCs and the CONM2 rewritten give the basic writing's A-set
    frequencies to 1e-9 below 1 kHz (the basic writing, MYSTRAN's own RBE3, is the reference; without the MPC
    writing they differed by up to 3e-2)."""
    f_b = _spacecraft_instrument_cd(spacecraft["basic"], 0)
    f_l = _spacecraft_instrument_cd(spacecraft["local"], 41)
    band = slice(6, int(np.searchsorted(f_b, 1000.0)))
    assert band.stop - band.start == 35 and f_b[6] > 1.0 > f_l[5]
    assert np.abs(f_l[band] / f_b[band] - 1.0).max() < 1e-9


def _spacecraft_on_rbe2(deck, instrument_cd: int):
    """The spacecraft deck with its instrument on an RBE2 (all six DOFs from one top corner, 102) instead of the
    RBE3, its grid given CD frame ``instrument_cd``; the A-set frequencies [Hz]."""
    bulk, extra = read_deck(deck)
    del bulk.rigid_elements[7201]
    bulk.add_rbe2(7201, 102, "123456", [7001])
    if instrument_cd:
        bulk.nodes[7001].cd, bulk.nodes[7001].cd_ref = instrument_cd, bulk.coords[instrument_cd]
    fe = a_set_matrices(bulk, case_control=["MPC = 2"], extra_bulk=extra, name=f"{deck.stem}-rbe2").without_null_dofs()
    lam = generalized_eigh(fe.stiffness.toarray(), fe.mass.toarray())[0]
    return np.sqrt(np.abs(lam)) / (2.0 * np.pi)


@pytest.mark.mystran
def test_spacecraft_instrument_mass_at_a_cylindrical_cd_grid(spacecraft, mystran_exe):
    """The instrument's CONM2 (inertia in basic) at a grid in the cylindrical frame 41, on an RBE2: with the
    rewritten CONM2 the same A-set frequencies as the basic writing to 1e-9 below 1 kHz (without the rewrite
    they differed by up to 2e-2)."""
    f_b = _spacecraft_on_rbe2(spacecraft["basic"], 0)
    f_l = _spacecraft_on_rbe2(spacecraft["local"], 41)
    band = slice(6, int(np.searchsorted(f_b, 1000.0)))
    assert band.stop - band.start > 30 and f_b[6] > 1.0
    assert np.abs(f_l[band] / f_b[band] - 1.0).max() < 1e-9
