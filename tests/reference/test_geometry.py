"""Reference satellite without the solver: actuator layout, meshes, deck cards, hinge estimate, parameters."""

import math
from collections import deque

import numpy as np
import pytest

from activemirror.errors import ConfigError
from activemirror.fem_import.deck import SUPPORTED_CARDS
from activemirror.fem_import.reference.builder import COMPONENTS, as_written
from activemirror.fem_import.reference.deck import build_deck, modal_deck_text, static_deck_text
from activemirror.fem_import.reference.layout import all_actuators, central_layout, petal_layout
from activemirror.fem_import.reference.mesh import ring_mesh
from activemirror.fem_import.reference.params import MirrorParams, reference_params

MIRROR = MirrorParams()


@pytest.fixture(scope="module")
def coarse_deck():
    return build_deck(reference_params("coarse"))


def test_actuator_count_and_groups():
    """Study §2: 36 actuators on the central mirror and 25 on each of the six petals, 186 in all."""
    xy, group = all_actuators(MIRROR, (6, 12, 18), (4, 6, 7, 8))
    assert xy.shape == (186, 2)
    assert np.bincount(group).tolist() == [36, 25, 25, 25, 25, 25, 25]


def test_actuator_density_nearly_uniform():
    """Area per actuator on the central annulus and on a petal agree within 15 % (study Fig. 2a: uniform)."""
    m = MIRROR
    central = math.pi * (m.central_radius**2 - m.central_hole_radius**2) / 36
    petal = (2 * m.petal_half_angle) / 2 * (m.outer_radius**2 - m.petal_inner_radius**2) / 25
    assert abs(central / petal - 1) < 0.15
    # nearest-neighbour spacing: its spread over all 186 actuators stays within ±30 % of the mean
    xy, _ = all_actuators(m, (6, 12, 18), (4, 6, 7, 8))
    d = np.linalg.norm(xy[:, None] - xy[None], axis=2) + np.eye(186) * 9
    nn = d.min(axis=1)
    assert nn.max() / nn.mean() < 1.3 and nn.min() / nn.mean() > 0.7


def test_mirror_to_actuator_angle_at_petal_edge():
    """Study §11: the angle between mirror normal and actuator axis reaches ≈ 18° at the petals' outer edge;
    for z = r²/(4f) it is atan(r/(2f)) (closed form)."""
    angle = math.degrees(math.atan(MIRROR.outer_radius / (2 * MIRROR.focal_length)))
    assert 17.0 < angle < 19.0


def _hops(tri, sources, n_nodes):
    """Graph distance (edges) from the nearest of ``sources`` to every node of a triangle mesh."""
    adj = [set() for _ in range(n_nodes)]
    for a, b, c in tri:
        adj[a] |= {b, c}
        adj[b] |= {a, c}
        adj[c] |= {a, b}
    dist = np.full(n_nodes, -1)
    owner = np.full(n_nodes, -1)
    queue = deque()
    for k, s in enumerate(sources):
        dist[s], owner[s] = 0, k
        queue.append(s)
    meet = np.inf
    while queue:
        u = queue.popleft()
        for v in adj[u]:
            if dist[v] < 0:
                dist[v], owner[v] = dist[u] + 1, owner[u]
                queue.append(v)
            elif owner[v] != owner[u]:
                meet = min(meet, dist[u] + dist[v] + 1)
    return meet


@pytest.mark.parametrize("divisions", [2, 4])
def test_actuators_are_nodes_separated_by_divisions(divisions):
    """Every actuator is a mesh node at its layout position, and at least ``divisions`` element edges separate
    any two actuators (the standard preset's "≥ 4 elements between neighbouring actuators")."""
    for layout, args in ((central_layout(MIRROR, (6, 12, 18)), (MIRROR.central_hole_radius, MIRROR.central_radius)),
                         (petal_layout(MIRROR, (4, 6, 7, 8)), (MIRROR.petal_inner_radius, MIRROR.outer_radius))):
        alpha = None if layout.counts.sum() == 36 else MIRROR.petal_half_angle
        mesh = ring_mesh(*args, layout, divisions, alpha)
        r, phi = layout.polar()
        np.testing.assert_allclose(mesh.xy[mesh.actuator_nodes], np.column_stack([r * np.cos(phi), r * np.sin(phi)]),
                                   atol=1e-12)
        assert divisions <= _hops(mesh.triangles, mesh.actuator_nodes, len(mesh.xy)) < np.inf


def test_mesh_area_converges_to_exact_plane_area():
    """Plane area of the ring meshes → π(R² − r²)·(2α/2π); the inscribed-polygon error of n chords is
    1 − sin(2π/n)/(2π/n) ≈ (2π/n)²/6 (closed form), so the error must fall with refinement and stay below it."""
    m = MIRROR
    exact = m.petal_half_angle * (m.outer_radius**2 - m.petal_inner_radius**2)
    errors = []
    for d in (1, 2, 4):
        mesh = ring_mesh(m.petal_inner_radius, m.outer_radius, petal_layout(m, (4, 6, 7, 8)), d, m.petal_half_angle)
        p = mesh.xy[mesh.triangles]
        area = 0.5 * np.abs(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])).sum()
        n = len(mesh.rings[-1]) - 1
        step = 2 * m.petal_half_angle / n
        errors.append(1 - area / exact)
        assert 0 <= errors[-1] <= 1 - math.sin(step) / step + 1e-12
    assert errors[2] < errors[1] < errors[0]


def test_deck_uses_only_supported_cards(coarse_deck):
    """Both decks pass the MYSTRAN card filter (no CBEAM, PCOMP, CDAMP, CONM2 offsets, PARAM,POST …)."""
    modal = modal_deck_text(coarse_deck, 10)
    static = static_deck_text(coarse_deck)
    names = {line[:8].strip().rstrip("*") for text in (modal, static) for line in text.split("BEGIN BULK")[1].splitlines()
             if line and line[0].isalpha() and not line.startswith("ENDDATA")}
    # DEBUG,48,1 (skip the O(N²) off-diagonal generalized-mass check) is the one card added after the filter
    assert names - {"DEBUG"} <= SUPPORTED_CARDS
    assert modal.count("\nDEBUG") == 1 and "DEBUG" not in static
    assert "PCOMP" not in names and "SPOINT" not in modal and "MPC" not in modal.split("BEGIN BULK")[1]
    assert static.count("\nSPOINT") == 186 and static.count("\nSLOAD") == 186


def test_sandwich_pshell_bending_ratio(coarse_deck):
    """Back-plane PSHELL 12I/T³ = (3d² + t_f²)/(4t_f²) with d = t_c + t_f (docs/design/nastran-io.md §8)."""
    bp = coarse_deck.params.backplane
    d, tf = bp.core_thickness + bp.skin_thickness, bp.skin_thickness
    pshells = [p for p in coarse_deck.bulk.properties.values() if p.type == "PSHELL" and p.mid3]
    assert any(p.twelveIt3 == as_written((3 * d * d + tf * tf) / (4 * tf * tf)) for p in pshells)


def test_hinge_stiffness_is_single_dof_estimate(coarse_deck):
    """k = (2πf)² J with f = 6 Hz (study §2) and J the petal's inertia about its hinge axis."""
    expected = (2 * math.pi * 6.0) ** 2 * coarse_deck.hinge_inertia
    assert coarse_deck.hinge_stiffness == pytest.approx(expected, rel=1e-6)  # 8-character PBUSH field
    kinds = [p for p in coarse_deck.bulk.properties.values() if p.type == "PBUSH" and p.Ki[4]]
    assert len(kinds) == 1 and 2 * kinds[0].Ki[4] == pytest.approx(coarse_deck.hinge_stiffness, rel=1e-12)


def test_mirror_mass_matches_plate_formula(coarse_deck):
    """Booked mirror mass = ρ·t·(surface area of the paraboloid), area by the closed form
    A(r) = π/(6a²)[(1 + 4a²r²)^{3/2} − 1] with a = 1/(4f), to the polygon error of the coarse mesh (< 1 %)."""
    m = coarse_deck.params.mirror
    a = 1 / (4 * m.focal_length)

    def cap(r):
        return math.pi / (6 * a * a) * ((1 + 4 * a * a * r * r) ** 1.5 - 1)

    central = m.material.rho * m.thickness * (cap(m.central_radius) - cap(m.central_hole_radius))
    petal = m.material.rho * m.thickness * (cap(m.outer_radius) - cap(m.petal_inner_radius)) * m.petal_half_angle / math.pi
    booked = [coarse_deck.grid_mass[coarse_deck.grid_component == COMPONENTS.index(n)].sum() for n in ("central_mirror", "petal_1")]
    # the stinger's upper bar books half its mass on the mirror grid: ρ_steel·A·L/2 per actuator
    act = coarse_deck.params.actuators
    stinger = 7850.0 * math.pi * (act.stinger_diameter / 2) ** 2 * act.stinger_free_length / 2
    assert booked[0] - 36 * stinger == pytest.approx(central, rel=1e-2)
    assert booked[1] - 25 * stinger == pytest.approx(petal, rel=1e-2)


@pytest.mark.parametrize("kwargs", [{"preset": "huge"}, {"hinge": "floppy"}, {"petal_hinge_hz": 0.1},
                                    {"hinge_stiffness": -1.0}])
def test_bad_parameters_raise_config_error(kwargs):
    preset = kwargs.pop("preset", "coarse")
    with pytest.raises(ConfigError):
        reference_params(preset, **kwargs)
