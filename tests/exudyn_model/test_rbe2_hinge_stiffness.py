"""The joint what-if ``stiffness_hz`` on the hinged bodies whose hinge is two RBE2s (``hinged_bodies(hinge="rbe2")``:
each leaves the rotation about the hinge line free, two CBUSHes of K5 = 40 N·m/rad resist it), beside the same
check on the CBUSH-hinged deck.

Cutting the hinge bushes splits nothing there (the RBE2s, rigid joints, tie the sides), so the single-DOF estimate
is the one zero-energy motion the linearized structure keeps at the bushes once their stiffness is removed
(:mod:`activemirror.exudyn_model.joints`). References: the deck's hinge stiffness (2 × 40 N·m/rad) and line (y);
the hinge mode of scipy on the structure's linearized K and M in the null space of its rigid joints; the hinge
mode of the FE model rebuilt from the deck with the bushes' K5 set to the what-if's stiffness (MYSTRAN A-set,
the import step's scipy eigen-solution).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.linalg as sla

from activemirror.errors import ConfigError
from activemirror.exudyn_model.from_map import structure_from_model
from activemirror.exudyn_model.joints import joint_line
from activemirror.exudyn_model.structure import linearized_matrices, rigid_joint_rows
from activemirror.fem_import.importer import import_deck
from activemirror.fem_import.model import load_femodel
from activemirror.fem_import.reduction.matrices import load_matrices
from activemirror.fem_import.sample_decks import hinged_bodies, write_sample
from activemirror.studies.setup.hinges import JointChange

pytestmark = [pytest.mark.slow, pytest.mark.mystran]

#: Fixed-interface modes kept per body [Hz] (as tests/exudyn_model/test_user_models.py).
CUTOFF_HZ = 2000.0
#: The deck's hinge: two CBUSHes of K5 = 40 N·m/rad about y.
HINGE_K_NM_PER_RAD = 2 * 40.0
#: The what-if's hinge frequency [Hz], far below the panel's modes (57 Hz and up).
SOFT_HZ = 2.0


def _import(deck_text: str, comps_text: str, root, name: str):
    src = root / f"{name}-src"
    src.mkdir()
    (src / "deck.bdf").write_text(deck_text)
    (src / "components.yaml").write_text(comps_text)
    import_deck(src / "deck.bdf", out_dir=root / name, components=src / "components.yaml", cutoff_hz=3000.0)
    fe, mats = load_femodel(root / name / "femodel.h5"), load_matrices(root / name / "matrices.npz")
    return fe, structure_from_model(fe, mats, cutoff_hz=CUTOFF_HZ)


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    """``{hinge: (FEModel, Structure)}`` of the hinged bodies (basic frames) with the RBE2 and the CBUSH hinge, and
    ``"rbe2-local"``: the RBE2 hinge in CP/CD frames (its base grids in the cylindrical frame about the line)."""
    root = tmp_path_factory.mktemp("rbe2_hinge")
    out = {}
    for key, frames, hinge in (("rbe2", "basic", "rbe2"), ("bush", "basic", "bush"), ("rbe2-local", "local", "rbe2")):
        deck, comps = write_sample(hinged_bodies(frames, hinge=hinge), root / f"{key}-sample")
        out[key] = _import(deck.read_text(), comps.read_text(), root, key)
    return out


def _modes_hz(structure) -> np.ndarray:
    """Frequencies [Hz] of scipy on the linearized K and M in the null space of the rigid joints."""
    m, k, blocks = linearized_matrices(structure)
    z = sla.null_space(rigid_joint_rows(structure, blocks)) if any(j.rigid for j in structure.joints) else None
    if z is not None:
        m, k = z.T @ m @ z, z.T @ k @ z
    lam = sla.eigvals(k, m)
    lam = np.sort(np.real(lam[np.isfinite(lam)]))
    return np.sqrt(np.abs(lam)) / (2.0 * np.pi)


def test_the_rbe2_hinge_has_a_single_dof_estimate(models):
    """The estimate's line and stiffness are the deck's; its frequency is the linearized hinge mode's within the
    estimate's accuracy, as on the CBUSH deck (bodies rigid: 0.9 % high here, 1.5 % there); the CP/CD-frame
    writing of the RBE2 deck gives the basic one's estimate."""
    for hinge, limit in (("rbe2", 0.012), ("bush", 0.02)):
        _, st = models[hinge]
        line = joint_line(st, "hinge")
        assert line.no_estimate == ""
        np.testing.assert_allclose(line.axis, [0.0, 1.0, 0.0], atol=1e-9)
        assert line.stiffness_nm_per_rad == pytest.approx(HINGE_K_NM_PER_RAD, rel=1e-6)
        f = _modes_hz(st)
        assert f[5] < 0.01 < 1.0 < f[6]       # six rigid-body modes, then the hinge
        assert 0.0 < line.frequency_hz / f[6] - 1.0 < limit
    # the RBE2 hinge written in CP/CD frames (CM 12345 in the cylindrical frame about the line): the same estimate
    basic, local = (joint_line(models[k][1], "hinge") for k in ("rbe2", "rbe2-local"))
    assert local.inertia_kgm2 == pytest.approx(basic.inertia_kgm2, rel=1e-9)
    assert local.stiffness_nm_per_rad == pytest.approx(basic.stiffness_nm_per_rad, rel=1e-9)


def test_stiffness_hz_on_the_rbe2_hinge_meets_the_fe_rebuild(models, tmp_path):
    """stiffness_hz = 2 Hz gives the linearized hinge mode at 2 Hz to 1e-3 on both decks (measured 2e-4 and 3e-4),
    and the RBE2 deck rebuilt with K5 = k'/2 on each hinge bush gives the same hinge mode (FE A-set) to 1e-3."""
    for hinge in ("rbe2", "bush"):
        _, st = models[hinge]
        changed = JointChange("hinge", stiffness_hz=SOFT_HZ)(st)
        f = _modes_hz(changed)
        assert f[6] == pytest.approx(SOFT_HZ, rel=1e-3)
    _, st = models["rbe2"]
    line = joint_line(st, "hinge")
    k_new = (2.0 * np.pi * SOFT_HZ) ** 2 * line.inertia_kgm2
    k5 = f"{k_new / 2.0:8.6f}"
    assert len(k5) == 8
    sample = hinged_bodies("basic", hinge="rbe2")
    old = "PBUSH         41       K      0.      0.      0.      0.     40.      0."
    assert sample.deck.count(old) == 1
    fe_new, _ = _import(sample.deck.replace(old, old.replace("     40.", k5)), sample.components, tmp_path, "soft")
    f_fe = fe_new.modes.frequencies_hz
    assert f_fe[5] < 0.01 and f_fe[6] == pytest.approx(SOFT_HZ, rel=1e-3)
    assert f_fe[6] == pytest.approx(_modes_hz(JointChange("hinge", stiffness_hz=SOFT_HZ)(st))[6], rel=1e-3)


def test_no_estimate_names_its_cause(models):
    """Where a rigid joint holds the hinge rotation too (back-plate to another base grid, all six motions), or
    the RBE2s leave more than it free (rotations not held), stiffness_hz is one ConfigError line naming that;
    stiffness_scale still applies."""
    _, st = models["rbe2"]
    rbe2 = next(j for j in st.joints if j.name == "rbe2_861")
    lock = dataclasses.replace(rbe2, name="lock", kind="lock", node_b=0, constrained=(1, 1, 1, 1, 1, 1))
    held = st.with_(joints=(*st.joints, lock))
    with pytest.raises(ConfigError, match=r"^structure.joints.hinge: .*\(the rigid joints hold every relative "
                                          r"motion of the named joints\); set stiffness_scale") as err:
        JointChange("hinge", stiffness_hz=SOFT_HZ)(held)
    assert "\n" not in str(err.value)
    assert JointChange("hinge", stiffness_scale=2.0)(held).joints
    loose = st
    for name in ("rbe2_861", "rbe2_862"):
        loose = loose.with_joint(name, constrained=(1, 1, 1, 0, 0, 0))
    with pytest.raises(ConfigError, match=r"structure has 3 free relative motions at them, not one"):
        JointChange("hinge", stiffness_hz=SOFT_HZ)(loose)
