"""Parameters of the reference LIDAR telescope satellite (study §2), SI units, and the mesh presets.

Every geometric, material and mass value of the stand-in model lives here as a field of a frozen dataclass,
with its unit and its origin: "study" for values taken from the reference study §2/§3/§11, "choice" for values
chosen to make a plausible small satellite. :func:`reference_params` returns the parameters of a preset
(``coarse``, ``standard``, ``fine``) and hinge option; everything else is derived from them.

Coordinates (basic system): z along the satellite spin axis and the actuator axes, origin at the vertex of the
primary paraboloid, light arriving from +z (the secondary mirror is at z ≈ 3 m); petal k (1…6) is centred on
the azimuth φ_k = (k − 1)·60° measured from +x.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass, field

from activemirror.errors import ConfigError

__all__ = [
    "Material",
    "MirrorParams",
    "ActuatorParams",
    "BackplaneParams",
    "HingeParams",
    "StructureParams",
    "MeshParams",
    "SolveParams",
    "ReferenceParams",
    "PRESETS",
    "HINGE_OPTIONS",
    "reference_params",
]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class Material:
    """Isotropic linear-elastic material (MAT1).

    Attributes
    ----------
    name : str
    E : float
        Young's modulus [Pa].
    nu : float
        Poisson's ratio [-].
    rho : float
        Density [kg/m³].
    """

    name: str
    E: float
    nu: float
    rho: float

    @property
    def G(self) -> float:
        """Shear modulus E / (2(1 + ν)) [Pa]."""
        return self.E / (2.0 * (1.0 + self.nu))


ZERODUR = Material("zerodur", 90.3e9, 0.243, 2530.0)  # study §2 (thickness 1 mm)
CFRP_SKIN = Material("cfrp_quasi_isotropic", 70.0e9, 0.30, 1600.0)  # choice: quasi-isotropic M55J-like laminate
STEEL = Material("steel", 210.0e9, 0.30, 7850.0)  # study §2: stingers are steel beams
ALUMINIUM = Material("aluminium", 70.0e9, 0.33, 2700.0)  # choice: bus frame, actuator housings, hinge beams
CFRP_TUBE = Material("cfrp_high_modulus", 120.0e9, 0.30, 1600.0)  # choice: spike, payload frame, baffle struts
TITANIUM = Material("titanium", 110.0e9, 0.33, 4430.0)  # choice: hinge brackets


@dataclass(frozen=True)
class MirrorParams:
    """The seven continuous 1 mm Zerodur mirrors on a paraboloid z = r²/(4f) (study §2, Fig. 2a).

    Attributes
    ----------
    focal_length : float
        f [m] (choice: 3.1 m gives the ≈ 18° mirror-to-actuator angle at the petals' outer edge, §11).
    outer_radius : float
        Petal outer radius [m] (study: 4 m diameter).
    central_radius : float
        Central mirror outer radius [m] (choice).
    central_hole_radius : float
        Radius of the central mirror's hole, through which the spike passes and light reaches the image sensor
        [m] (choice).
    petal_inner_radius : float
        Petal inner radius [m] (choice: a 10 mm radial gap to the central mirror).
    petal_gap_deg : float
        Angular gap between neighbouring petals [deg] (choice: 0.5°, 7.5 mm at the inner and 17 mm at the
        outer edge).
    thickness : float
        Mirror thickness [m] (study: 1 mm).
    material : Material
        Zerodur (study).
    """

    focal_length: float = 3.1
    outer_radius: float = 2.0
    central_radius: float = 0.85
    central_hole_radius: float = 0.15
    petal_inner_radius: float = 0.86
    petal_gap_deg: float = 0.5
    thickness: float = 1.0e-3
    material: Material = ZERODUR

    @property
    def petal_half_angle(self) -> float:
        """Half the angular width of one petal [rad]."""
        return math.radians(30.0 - 0.5 * self.petal_gap_deg)

    def sag(self, r):
        """Mirror surface height z = r²/(4f) [m] at radius ``r`` [m]."""
        return r * r / (4.0 * self.focal_length)


@dataclass(frozen=True)
class ActuatorParams:
    """Voice-coil actuators: a steel stinger guided by two bearings in the back-plane (study §2, Fig. 2b).

    Attributes
    ----------
    central_rings : tuple of int
        Actuators per ring on the central mirror (36 in all, study §2), rings at equal radial spacing.
    petal_rings : tuple of int
        Actuators per ring on each petal (25 in all, study §2).
    bearing_transverse_stiffness : float
        Each bearing, across the actuator axis [N/m] (study: 6000 kN/m).
    bearing_axial_stiffness : float
        Each bearing, along the axis [N/m] (study: 1 N/m, the fictitious stiffness holding the mirrors' rigid
        motions).
    body_mass : float
        Mass of the fixed actuator body [kg], half on each back-plane skin (study: 0.1 kg).
    stinger_free_length : float
        Stinger length between the mirror and the back-plane's upper skin [m] (choice).
    stinger_diameter : float
        Solid steel stinger diameter [m] (choice: 8 mm; its bending, 3EI/L³ ≈ 4.7e6 N/m over the free length,
        acts in series with the 6000 kN/m bearing as the mirror's in-plane support. A much thinner stinger
        leaves the petal mirrors' tilt modes among the hinge modes, where they hybridise with the hinge rotation
        and cap the stiffened petal modes below 20 Hz).
    body_outer_diameter, body_wall : float
        Aluminium housing tube across the back-plane [m] (choice); it carries no mass of its own (the body
        mass is the 0.1 kg above).
    axis : tuple of float
        Actuator axis in basic (study: all parallel to the spin axis z).
    """

    central_rings: tuple[int, ...] = (6, 12, 18)
    petal_rings: tuple[int, ...] = (4, 6, 7, 8)
    bearing_transverse_stiffness: float = 6.0e6
    bearing_axial_stiffness: float = 1.0
    body_mass: float = 0.1
    stinger_free_length: float = 0.03
    stinger_diameter: float = 8.0e-3
    body_outer_diameter: float = 20.0e-3
    body_wall: float = 2.0e-3
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)

    @property
    def n_central(self) -> int:
        """Actuators on the central mirror."""
        return int(sum(self.central_rings))

    @property
    def n_petal(self) -> int:
        """Actuators on each petal."""
        return int(sum(self.petal_rings))


@dataclass(frozen=True)
class BackplaneParams:
    """Sandwich back-plane under each mirror (study §2: two laminate skins and a honeycomb core).

    Modelled as one PSHELL per back-plane at the sandwich mid-surface (MID1 = MID2 = skin, 12I/T³ from the skin
    separation, MID3 = core shear, core mass as NSM), which MYSTRAN reproduces to 0.02 % (mystran.md §1); the
    back-plane's mid-surface is the mirror paraboloid shifted down by ``stinger_free_length + depth/2``.

    Attributes
    ----------
    skin_thickness : float
        Each CFRP skin [m] (choice: 1 mm).
    skin : Material
        Quasi-isotropic CFRP (choice: E = 70 GPa; near-zero CTE like Zerodur, as §2 requires; thermal loads
        are not part of this model).
    core_thickness : float
        Honeycomb core depth [m] (choice: 40 mm).
    core_density : float
        [kg/m³] (choice: 50 kg/m³ aluminium honeycomb).
    core_shear_modulus : float
        Transverse shear modulus of the core [Pa] (choice: 200 MPa, between the L and W values of a
        50 kg/m³ 5052 honeycomb).
    """

    skin_thickness: float = 1.0e-3
    skin: Material = CFRP_SKIN
    core_thickness: float = 0.04
    core_density: float = 50.0
    core_shear_modulus: float = 200.0e6

    @property
    def depth(self) -> float:
        """Distance between the skins' mid-planes d = t_c + t_f [m]."""
        return self.core_thickness + self.skin_thickness

    @property
    def bending_ratio(self) -> float:
        """PSHELL 12I/T³ = (3d² + t_f²)/(4t_f²) for T = 2t_f (nastran-io.md §8)."""
        tf = self.skin_thickness
        return (3.0 * self.depth**2 + tf * tf) / (4.0 * tf * tf)

    @property
    def core_areal_mass(self) -> float:
        """Core mass per area, written as PSHELL NSM [kg/m²]."""
        return self.core_density * self.core_thickness


@dataclass(frozen=True)
class HingeParams:
    """Petal hinges: two ball-bearing hinges per petal on the petal back-plane's inner edge (study §2, §11).

    The rotational stiffness about the hinge axis sets the first petal modes. Either ``stiffness`` is given,
    or it is derived from ``target_hz`` by the single-degree-of-freedom estimate k = (2πf)² J with J the
    petal's inertia about the hinge axis (:func:`.deck.petal_hinge_inertia`).

    Attributes
    ----------
    target_hz : float or None
        Wanted first petal-hinge frequency [Hz] (study: 6 Hz first design, ≥ 20 Hz stiffened).
    stiffness : float or None
        Total rotational stiffness of one petal's hinge line about its axis [N·m/rad].
    hinge_angle_deg : float
        Azimuth of the two hinges from the petal centre line [deg] (choice).
    translational_stiffness : float
        Each hinge's stiffness in translation [N/m] (choice: stiff ball bearing).
    """

    target_hz: float | None = 6.0
    stiffness: float | None = None
    hinge_angle_deg: float = 20.0
    translational_stiffness: float = 1.0e8


@dataclass(frozen=True)
class StructureParams:
    """The central body, solar panels, baffle and spike (study §2, simplified; all values are choices).

    Attributes
    ----------
    payload_bottom_z : float
        Bottom of the payload repository = top of the bus [m].
    bus_half_width, bus_height : float
        Square bus box [m].
    bus_wall_areal_mass : float
        Bus walls: aluminium-honeycomb panels, mass per area [kg/m²] (1 mm Al equivalent for stiffness).
    equipment_masses : tuple of float
        Four equipment dummies on the bus floor [kg] (study: "equipment dummies").
    tank_mass : float
        Propellant tank at the bus centre [kg].
    payload_mass : float
        Payload electronics in the payload repository [kg].
    panel_span, panel_width, panel_offset : float
        Each solar panel along ±y, its width along x, and its hinge-beam length from the bus wall [m].
    panel_areal_mass : float
        [kg/m²].
    baffle_radius : float
        Radius of the baffle cylinder [m].
    baffle_base_z : float
        Height of the baffle base ring [m].
    baffle_height, baffle_asymmetry : float
        Top height above the base ring is ``baffle_height + baffle_asymmetry·cos φ`` [m] (study: asymmetric).
    baffle_foil_areal_mass : float
        Foils, carried as NSM on the truss members [kg/m²].
    spike_top_z : float
        Height of the secondary mirror's mounting triangle [m] (study: about 3 m).
    spike_base_depth : float
        Depth of the spike's foot below the central back-plane [m].
    spike_radius, spike_wall : float
        CFRP spike tube (a CBAR; the study used shells) [m]; sets the first spike bending (≈ 20 Hz, §11).
    secondary_mass : float
        Secondary mirror optics as a concentrated mass [kg].
    secondary_radius : float
        Radius of the triangle of the three mounting (LOS) grids [m].
    sensor_mass : float
        Image sensor at the primary's vertex [kg].
    """

    payload_bottom_z: float = -0.9
    bus_half_width: float = 0.9
    bus_height: float = 1.2
    bus_wall_areal_mass: float = 4.0
    equipment_masses: tuple[float, ...] = (80.0, 80.0, 70.0, 70.0)
    tank_mass: float = 120.0
    payload_mass: float = 60.0
    panel_span: float = 3.0
    panel_width: float = 1.6
    panel_offset: float = 0.4
    panel_areal_mass: float = 3.0
    baffle_radius: float = 2.3
    baffle_base_z: float = -0.3
    baffle_height: float = 2.3
    baffle_asymmetry: float = 0.8
    baffle_foil_areal_mass: float = 0.2
    spike_top_z: float = 3.0
    spike_base_depth: float = 0.45
    spike_radius: float = 0.12
    spike_wall: float = 3.5e-3
    secondary_mass: float = 10.0
    secondary_radius: float = 0.2
    sensor_mass: float = 2.0


@dataclass(frozen=True)
class MeshParams:
    """Mesh density.

    Attributes
    ----------
    mirror_divisions : int
        Element edges between neighbouring actuators on the mirrors (issue: ≥ 4 for ``standard``).
    backplane_divisions : int
        The same on the back-planes (stiff sandwich: coarser).
    bus_divisions : int
        Quads along each bus wall edge.
    """

    mirror_divisions: int = 2
    backplane_divisions: int = 1
    bus_divisions: int = 6


@dataclass(frozen=True)
class SolveParams:
    """Eigen-solution and cut-off.

    Attributes
    ----------
    n_modes : int
        Roots requested per MYSTRAN run (EIGRL N; no band form, mystran.md §4).
    cutoff_hz : float
        Modes kept up to this frequency [Hz] (study §3: 1000 Hz).
    timeout_s : float
        Wall-clock limit per MYSTRAN run [s].
    max_slices : int
        Shifted Lanczos runs at most (:mod:`.eigen`); 1 = a single run from σ = −1.
    budget_s : float
        Planned solver CPU time of the eigen-solution [s]; exceeding it logs a warning (slices are capped by
        ``max_slices`` only, so the kept modes never depend on machine load or on the cache).
    workers : int
        Slices solved at once (MYSTRAN is single-threaded; one process per slice). Part of the inputs: the
        slices planned, hence the result, depend on it, never on timing.
    """

    n_modes: int = 120
    cutoff_hz: float = 1000.0
    timeout_s: float = 1200.0
    max_slices: int = 1
    budget_s: float = 600.0
    workers: int = 1


@dataclass(frozen=True)
class ReferenceParams:
    """All parameters of one reference model."""

    preset: str = "coarse"
    mirror: MirrorParams = field(default_factory=MirrorParams)
    actuators: ActuatorParams = field(default_factory=ActuatorParams)
    backplane: BackplaneParams = field(default_factory=BackplaneParams)
    hinge: HingeParams = field(default_factory=HingeParams)
    structure: StructureParams = field(default_factory=StructureParams)
    mesh: MeshParams = field(default_factory=MeshParams)
    solve: SolveParams = field(default_factory=SolveParams)
    modal_damping: float = 0.005  # study §3, every mode

    def with_(self, **changes) -> ReferenceParams:
        """Return a copy with fields replaced."""
        return dataclasses.replace(self, **changes)


PRESETS = {
    "coarse": (MeshParams(2, 1, 4), SolveParams(n_modes=150, timeout_s=300.0)),
    # standard: about a hundred roots per slice cost the least MYSTRAN CPU per root on this mesh (a fixed cost
    # per run, a Lanczos cost growing faster than the number of roots); two slices run at once, one per core
    # (docs/design/fem_import.md, "Spectrum slices").
    "standard": (MeshParams(4, 2, 6), SolveParams(n_modes=100, timeout_s=600.0, max_slices=90, budget_s=1100.0,
                                                  workers=2)),
    "fine": (MeshParams(6, 3, 8), SolveParams(n_modes=100, timeout_s=1200.0)),
}

#: Hinge options as single-DOF target frequencies [Hz]: study §2 first design (6 Hz) and the stiffened design
#: of §11 (first petal modes ≥ 20 Hz). The single-DOF estimate ignores the support and the coupling with the
#: spike bending (≈ 19 Hz, study §11) and the petal mirrors, which lower the solved frequency, more so on the
#: finer meshes; the stiffened option therefore aims well above 20 Hz.
HINGE_OPTIONS = {"baseline": 6.0, "stiffened": 45.0}


def reference_params(preset: str = "coarse", *, hinge: str = "baseline", petal_hinge_hz: float | None = None,
                     hinge_stiffness: float | None = None) -> ReferenceParams:
    """Parameters of a preset with a hinge option.

    Parameters
    ----------
    preset : {"coarse", "standard", "fine"}
    hinge : {"baseline", "stiffened"}
        Target first petal-hinge frequency 6 Hz or 22 Hz (study §2, §11).
    petal_hinge_hz : float, optional
        Any target frequency [Hz] in (0.5, 200], overriding ``hinge``.
    hinge_stiffness : float, optional
        Rotational stiffness of one petal's hinge line [N·m/rad], overriding both.

    Raises
    ------
    ConfigError
        For an unknown preset or hinge option or an out-of-range value.
    """
    if preset not in PRESETS:
        raise ConfigError(f"preset {preset!r} is unknown; allowed: {', '.join(PRESETS)}")
    if hinge not in HINGE_OPTIONS:
        raise ConfigError(f"hinge {hinge!r} is unknown; allowed: {', '.join(HINGE_OPTIONS)}")
    target = HINGE_OPTIONS[hinge]
    if petal_hinge_hz is not None:
        if not 0.5 < float(petal_hinge_hz) <= 200.0:
            raise ConfigError(f"petal_hinge_hz = {petal_hinge_hz} Hz is out of range; allowed: (0.5, 200] Hz")
        target = float(petal_hinge_hz)
    hinge_params = HingeParams(target_hz=target)
    if hinge_stiffness is not None:
        if not 0.0 < float(hinge_stiffness) < 1.0e9:
            raise ConfigError(f"hinge_stiffness = {hinge_stiffness} N·m/rad is out of range; allowed: (0, 1e9) N·m/rad")
        hinge_params = HingeParams(target_hz=None, stiffness=float(hinge_stiffness))
    mesh, solve = PRESETS[preset]
    return ReferenceParams(preset=preset, hinge=hinge_params, mesh=mesh, solve=solve)
