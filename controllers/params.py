"""Vehicle and medium parameters: the one source of truth shared by the sim and the controllers.

Frames: world is ENU-like with z up (MuJoCo's convention); body is x forward, y left, z up
(FLU). The MAVLink edge converts to NED/FRD; nothing else does.

Values marked "authors" come from the HUAUV model the paper's authors published (RotorS/UUV
Simulator description of the Drews-Jr et al. vehicle) and are quoted in docs/design.md. Everything
else is our estimate, with its reasoning on the line; see docs/physics.md for the long form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

GRAVITY_MPS2 = 9.81
RHO_AIR_KGPM3 = 1.225  # ISA sea level
RHO_WATER_KGPM3 = 1000.0  # fresh water tank


@dataclass(frozen=True)
class MediumDrag:
    """Linear + quadratic drag on the body axes (x, y, z) and angular damping, one medium.

    Force on axis i: -(lin_i * v_i + quad_i * |v_i| v_i), v in the body frame relative to the
    medium. Torque: -(ang_lin_i * w_i + ang_quad_i * |w_i| w_i).
    """

    lin_nspm: tuple[float, float, float]
    quad_ns2pm2: tuple[float, float, float]
    ang_lin_nmsprad: tuple[float, float, float]
    ang_quad_nms2prad2: tuple[float, float, float]


def _quad(rho: float, cd: float, area_m2: float) -> float:
    return 0.5 * rho * cd * area_m2


# Projected areas of the open frame: side 0.47 x 0.09 m; top 0.47 x 0.47 m, of which about 35 %
# is solid (arms, electronics box, rotor guards), as for an open quadrotor frame.
_SIDE_AREA_M2 = 0.47 * 0.09
_TOP_AREA_M2 = 0.35 * 0.47 * 0.47
# Bluff-body drag coefficients (Hoerner, Fluid-Dynamic Drag, 1965): about 1.0 for a box face
# side-on, 1.2 for a perforated flat plate face-on.
_CD_SIDE = 1.0
_CD_TOP = 1.2

AIR_DRAG = MediumDrag(
    # RotorS rotor_drag_coefficient (8.06e-5 N s/m per rotor at hover speed ~ 800 rad/s) gives
    # about 0.26 N s/m over four rotors in the horizontal plane; small in z.
    lin_nspm=(0.26, 0.26, 0.05),
    quad_ns2pm2=(
        _quad(RHO_AIR_KGPM3, _CD_SIDE, _SIDE_AREA_M2),
        _quad(RHO_AIR_KGPM3, _CD_SIDE, _SIDE_AREA_M2),
        _quad(RHO_AIR_KGPM3, _CD_TOP, _TOP_AREA_M2),
    ),
    ang_lin_nmsprad=(0.002, 0.002, 0.002),
    ang_quad_nms2prad2=(0.0005, 0.0005, 0.0005),
)

WATER_DRAG = MediumDrag(
    # Linear (skin friction / laminar) terms of the order used for small ROVs in UUV Simulator
    # (BlueROV2 description: 4 to 6 N s/m on translation); scaled to this smaller frame.
    lin_nspm=(2.0, 2.0, 3.0),
    quad_ns2pm2=(
        _quad(RHO_WATER_KGPM3, _CD_SIDE, _SIDE_AREA_M2),
        _quad(RHO_WATER_KGPM3, _CD_SIDE, _SIDE_AREA_M2),
        _quad(RHO_WATER_KGPM3, _CD_TOP, _TOP_AREA_M2),
    ),
    ang_lin_nmsprad=(0.3, 0.3, 0.3),
    ang_quad_nms2prad2=(0.2, 0.2, 0.2),
)


@dataclass(frozen=True)
class VehicleParams:
    """The HUAUV. Units in the names; body frame FLU; rotor i at angle rotor_angles_deg[i]."""

    mass_kg: float = 1.93  # authors
    # Authors: diag(0.0347563, 0.0458929, 0.0977). That Izz breaks the triangle inequality
    # (Ixx + Iyy = 0.0806 < Izz), which no rigid body satisfies and MuJoCo rejects; we use the
    # planar-body limit Izz = Ixx + Iyy, the closest physical value for this flat hull.
    inertia_kgm2: tuple[float, float, float] = (0.0347563, 0.0458929, 0.0806492)
    hull_size_m: tuple[float, float, float] = (0.47, 0.47, 0.09)  # authors (bounding box)
    arm_length_m: float = 0.27895  # authors
    # X configuration: front-right, back-left, front-left, back-right (RotorS firefly order is
    # different; this order makes the allocation matrix readable).
    rotor_angles_deg: tuple[float, float, float, float] = (-45.0, 135.0, 45.0, -135.0)
    # +1: rotor turns counter-clockwise seen from above (reaction torque on the body is -z).
    rotor_spin: tuple[int, int, int, int] = (1, 1, -1, -1)
    # Rotor hubs on the hull mid-plane (ducted props inside the 9 cm hull). With hubs on the top
    # face, a positively buoyant vehicle floats with its rotors above the waterline and can
    # never push itself under: a real design constraint, not a tuning choice.
    rotor_height_m: float = 0.0
    thrust_coeff_air_nps2: float = 8.54858e-6  # k_f in air, N/(rad/s)^2, authors
    moment_constant_m: float = 0.016  # reaction torque / thrust, authors (same in both media)
    max_rotor_speed_air_radps: float = 1838.0  # authors
    motor_tau_up_s: float = 0.0125  # authors
    motor_tau_down_s: float = 0.025  # authors
    # Underwater the ESCs run in bidirectional ("3D") mode, as on ROV thrusters, so a slightly
    # buoyant vehicle can push down to hold depth. In air the rotors only spin forward.
    reversible_in_water: bool = True
    # Net buoyancy as a fraction of weight, fully submerged: -18 %, trimmed heavy (3.4 N). A
    # quadrotor's only horizontal force underwater is its tilted thrust, and at constant depth
    # the thrust's vertical part must carry the net weight, so the horizontal authority is
    # |net weight| tan(tilt): near neutral (the old +1.5 %) a 25 deg lean gives 0.13 N against
    # the 1.8 N of drag at 0.25 m/s. Trimmed heavy, as the Loon-Copter floods its ballast tank
    # to dive (Maia et al., IROS 2017), 3.4 N tan(25 deg) = 1.6 N holds about 0.25 m/s at a lean
    # the levelled sonar and the surface allow (docs/physics.md). The price: without power it
    # sinks (the tank floor is 1.5 m down).
    net_buoyancy_fraction: float = -0.18
    # Centre of buoyancy above the centre of mass (body z), for a restoring moment.
    cob_height_m: float = 0.02
    # Propeller radius (RotorS firefly `radius_rotor`, 0.1 m); sets the depth scale of the
    # ventilation curve below (thrust loss near the surface is a function of h / R).
    rotor_radius_m: float = 0.1
    # --- propeller with inflow and run astern (docs/physics.md, "Propellers") -----------------
    # T = rho n^2 D^4 K_T(J), Q = rho n^2 D^5 K_Q(J), J = V_a / (n D) the advance ratio, linear
    # open-water curves K_T = K_T0 (1 - J / J_T0), K_Q = K_Q0 (1 - J / J_Q0), with K_T0 and K_Q0
    # the static k_f and moment constant above (so hover and the static allocation are those at
    # J = 0). J_T0 = 0.6: zero thrust a little beyond the geometric pitch ratio (assumed 0.5, a
    # 10 x 5 in prop; the authors give no pitch), where cambered sections still lift. J_Q0 = 1.0
    # keeps the open-water efficiency J K_T / (2 pi K_Q) below 0.45 (with J_Q0 = J_T0 it would
    # pass 1 at J = 0.5, impossible).
    prop_zero_thrust_advance: float = 0.6
    prop_zero_torque_advance: float = 1.0
    # Thrust (and torque) of the fixed-pitch prop run astern, as a fraction of ahead at the same
    # |n|: the marine figure for fixed-pitch propellers, about 60-70 % (Carlton, Marine
    # Propellers and Propulsion); the asymmetric forward/reverse coefficients of Fossen (2011)
    # and Bachmayer et al. (2000).
    prop_reverse_ratio: float = 0.65
    # Fraction of the 0.47 x 0.47 m top face that is solid (arms, electronics box, guards); the
    # same figure the face-on drag area uses (_TOP_AREA_M2).
    top_solidity: float = 0.35
    air_drag: MediumDrag = field(default=AIR_DRAG)
    water_drag: MediumDrag = field(default=WATER_DRAG)

    # --- added mass (potential flow, body axes, fully submerged; docs/physics.md) -----------
    @property
    def added_mass_kg(self) -> tuple[float, float, float]:
        """Surge, sway: strip theory of the 0.47 x 0.09 m side face moving broadside, rho pi
        (h/2)^2 per metre of face (2-D flat plate, Newman 1977 Table 4.1). Heave: the solid part
        of the top face as the circular disc of the same area, 8/3 rho a^3 (Lamb 1932 s.108)."""
        lx, ly, h = self.hull_size_m
        strip = RHO_WATER_KGPM3 * math.pi * (h / 2.0) ** 2  # kg per metre of face
        a = self.equivalent_disc_radius_m
        return (strip * ly, strip * lx, 8.0 / 3.0 * RHO_WATER_KGPM3 * a**3)

    @property
    def added_inertia_kgm2(self) -> tuple[float, float, float]:
        """Roll, pitch: the same disc turning about a diameter, 16/45 rho a^5 (Lamb 1932 s.108).
        Yaw: strip theory of the four side faces, each a plate of length L turning about its
        centre, rho pi (h/2)^2 L^3 / 12 per face (the faces' interaction is neglected)."""
        lx, ly, h = self.hull_size_m
        strip = RHO_WATER_KGPM3 * math.pi * (h / 2.0) ** 2
        a = self.equivalent_disc_radius_m
        j_disc = 16.0 / 45.0 * RHO_WATER_KGPM3 * a**5
        j_yaw = 2.0 * strip * (lx**3 + ly**3) / 12.0
        return (j_disc, j_disc, j_yaw)

    @property
    def equivalent_disc_radius_m(self) -> float:
        """Radius of the disc with the solid top-face area (top_solidity of lx * ly)."""
        lx, ly, _ = self.hull_size_m
        return math.sqrt(self.top_solidity * lx * ly / math.pi)

    # --- derived (never stored twice) -----------------------------------------------------
    @property
    def weight_n(self) -> float:
        return self.mass_kg * GRAVITY_MPS2

    @property
    def displaced_volume_m3(self) -> float:
        """Volume of water displaced when fully submerged (gives the net buoyancy fraction)."""
        return self.mass_kg * (1.0 + self.net_buoyancy_fraction) / RHO_WATER_KGPM3

    @property
    def full_buoyancy_n(self) -> float:
        return RHO_WATER_KGPM3 * GRAVITY_MPS2 * self.displaced_volume_m3

    @property
    def net_buoyancy_n(self) -> float:
        """Buoyancy minus weight when fully submerged (positive: floats up)."""
        return self.full_buoyancy_n - self.weight_n

    def rotor_positions_m(self) -> tuple[tuple[float, float, float], ...]:
        """Rotor hub positions in the body frame (FLU)."""
        out = []
        for a in self.rotor_angles_deg:
            r = math.radians(a)
            out.append(
                (self.arm_length_m * math.cos(r), self.arm_length_m * math.sin(r), self.rotor_height_m)
            )
        return tuple(out)

    def thrust_coeff(self, rho_kgpm3: float) -> float:
        """k_f in a medium of density rho: thrust scales with density (momentum theory)."""
        return self.thrust_coeff_air_nps2 * rho_kgpm3 / RHO_AIR_KGPM3

    def max_rotor_speed(self, rho_kgpm3: float) -> float:
        """Rotor speed limit in a medium. The ESC limits motor current, i.e. torque, and the
        propeller torque is km k_f(rho) w^2, so the limit scales as sqrt(rho_air / rho): the
        same maximum thrust in both media, at a rotor speed 29x lower in water."""
        return self.max_rotor_speed_air_radps * math.sqrt(RHO_AIR_KGPM3 / rho_kgpm3)

    def min_rotor_speed(self, rho_kgpm3: float) -> float:
        """Lowest allowed (signed) rotor speed: reversed thrust only in water."""
        if self.reversible_in_water and rho_kgpm3 > 10.0 * RHO_AIR_KGPM3:
            return -self.max_rotor_speed(rho_kgpm3)
        return 0.0

    @property
    def prop_diameter_m(self) -> float:
        return 2.0 * self.rotor_radius_m

    def prop_inflow_gains(self) -> tuple[float, float]:
        """(k_T, k_Q), s/m per rad/s: with w in rad/s, K(J) = K0 (1 - J/J0) is
        k_f(rho) (w|w| - k |w| V_a) for thrust (k = 2 pi / (D J_T0)) and the same with J_Q0 for
        the torque's thrust-equivalent (torque = moment constant times it)."""
        d = self.prop_diameter_m
        return (2.0 * math.pi / (d * self.prop_zero_thrust_advance),
                2.0 * math.pi / (d * self.prop_zero_torque_advance))

    @property
    def max_thrust_per_rotor_n(self) -> float:
        return self.thrust_coeff_air_nps2 * self.max_rotor_speed_air_radps**2

    def hover_rotor_speed_air_radps(self) -> float:
        """sqrt(m g / (4 k_f)): the rotor speed that holds the vehicle in air."""
        return math.sqrt(self.weight_n / (4.0 * self.thrust_coeff_air_nps2))


DEFAULT_VEHICLE = VehicleParams()


def medium_density(submerged: bool) -> float:
    return RHO_WATER_KGPM3 if submerged else RHO_AIR_KGPM3
