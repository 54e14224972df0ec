"""DELTA D4-500 with Codourey's simplified dynamics (REFERENCE.md section 2).

Frame: origin at the base centre, z up, plate below.  Arm i lies in the vertical plane at azimuth
phi_i; theta_i is measured *below* the horizontal.  Forearm inertia is neglected and each forearm's
mass is split r to the elbow and 1 - r to the plate, which turns the closed chain into three
independent arm inertias I_b plus one point mass m_nt at the plate:

    tau = I_b theta'' - g k_G cos(theta) + J^T m_nt (p'' + g e_z),   p' = J theta'.

Everything is vectorised over a leading axis of N points.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from robots.base import PathDynamics, Robot, UnreachableError

GRAVITY = 9.81


@dataclass(frozen=True)
class DeltaParams:
    """Table 1 of the paper; override any field with dataclasses.replace or keyword arguments."""

    LA: float = 0.15  # arm length (m)
    LB: float = 0.40  # forearm length (m)
    RA: float = 0.10  # base centre to motor axis (m)
    RB: float = 0.04  # plate centre to plate joint (m)
    m_n: float = 0.222  # travelling plate (kg)
    m_ab: float = 0.248  # forearm (kg)
    m_br: float = 0.14  # arm (kg)
    m_c: float = 0.042  # elbow (kg)
    I_m: float = 3.96e-5  # motor inertia (kg m^2), gear ratio 1
    r: float = 2.0 / 3.0  # share of forearm mass lumped at the elbow
    tau_max: float = 35.2  # Nm, symmetric
    vmax: float = 20.0  # rad/s: the suite's own choice (the paper gives none)
    azimuths_deg: tuple[float, float, float] = field(default=(0.0, 120.0, 240.0))

    @property
    def I_b(self) -> float:
        return self.I_m + self.LA**2 * (self.m_br / 3 + self.m_c + self.r * self.m_ab)

    @property
    def m_nt(self) -> float:
        return self.m_n + 3 * (1 - self.r) * self.m_ab

    @property
    def k_G(self) -> float:
        return self.LA * (self.m_br / 2 + self.m_c + self.r * self.m_ab)


class Delta(Robot):
    name = "delta"
    n_joints = 3

    def __init__(self, params: DeltaParams | None = None):
        self.params = params or DeltaParams()
        self.default_tau_max = self.params.tau_max
        self.default_vmax = self.params.vmax

    def describe(self) -> str:
        return "delta: DELTA D4-500, Codourey's simplified dynamics, 3 joints"

    @cached_property
    def _phi(self) -> np.ndarray:
        return np.deg2rad(np.asarray(self.params.azimuths_deg))

    # --- kinematics -------------------------------------------------------------------------
    def _arm_frame(self, p: np.ndarray):
        """(u, v, w) of REFERENCE.md per arm, each (N, 3)."""
        P = self.params
        x, y, z = p[:, 0:1], p[:, 1:2], p[:, 2:3]
        cph, sph = np.cos(self._phi), np.sin(self._phi)
        u = x * cph + y * sph + P.RB - P.RA
        v = -x * sph + y * cph
        w = np.broadcast_to(z, u.shape)
        return u, v, w

    def inverse_kinematics(self, p: np.ndarray) -> np.ndarray:
        P = self.params
        p = np.atleast_2d(np.asarray(p, dtype=float))
        u, v, w = self._arm_frame(p)
        K = (u**2 + v**2 + w**2 + P.LA**2 - P.LB**2) / (2 * P.LA)
        R = np.sqrt(u**2 + w**2)
        bad = ~(np.abs(K) <= R) | ~np.isfinite(K)
        if bad.any():
            i = int(np.argmax(bad.any(axis=1)))
            raise UnreachableError(
                f"point {i} at ({p[i, 0]:.4f}, {p[i, 1]:.4f}, {p[i, 2]:.4f}) m is outside the "
                "DELTA workspace", i, p[i])
        return -np.arctan2(w, u) - np.arccos(K / R)

    def elbows(self, theta: np.ndarray) -> np.ndarray:
        """Elbow positions C_i, (N, 3 arms, 3 xyz)."""
        P = self.params
        theta = np.atleast_2d(theta)
        rad = P.RA + P.LA * np.cos(theta)
        cph, sph = np.cos(self._phi), np.sin(self._phi)
        return np.stack([rad * cph, rad * sph, -P.LA * np.sin(theta)], axis=-1)

    def _joint_offsets(self) -> np.ndarray:
        """Rz(phi_i) [RB, 0, 0] for each arm, (3, 3)."""
        return self.params.RB * np.stack(
            [np.cos(self._phi), np.sin(self._phi), np.zeros(3)], axis=-1)

    def forward_kinematics(self, theta: np.ndarray) -> np.ndarray:
        """Plate position (N, 3): intersection of three spheres of radius LB, the lower one."""
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        c = self.elbows(theta) - self._joint_offsets()  # sphere centres
        c1, c2, c3 = c[:, 0], c[:, 1], c[:, 2]
        # Subtracting sphere equations gives two planes; solve along their intersection line.
        A = np.stack([c2 - c1, c3 - c1], axis=1)  # (N, 2, 3)
        rhs = 0.5 * np.stack([(c2**2).sum(1) - (c1**2).sum(1), (c3**2).sum(1) - (c1**2).sum(1)], 1)
        d = np.cross(A[:, 0], A[:, 1])  # line direction
        # a point on the line: minimum-norm solution of A x = rhs
        x0 = np.einsum("nij,nj->ni", np.linalg.pinv(A), rhs)
        e = x0 - c1
        dd = (d**2).sum(1)
        b = (d * e).sum(1)
        cc = (e**2).sum(1) - self.params.LB**2
        disc = np.sqrt(np.maximum(b**2 - dd * cc, 0.0))
        t1, t2 = (-b + disc) / dd, (-b - disc) / dd
        p1, p2 = x0 + t1[:, None] * d, x0 + t2[:, None] * d
        return np.where((p1[:, 2] < p2[:, 2])[:, None], p1, p2)

    def _S_D(self, p: np.ndarray, theta: np.ndarray):
        """Forearm vectors s_i (N,3,3), b_i = dC_i/dtheta_i (N,3,3) and s_i^T b_i (N,3)."""
        P = self.params
        s = p[:, None, :] + self._joint_offsets()[None] - self.elbows(theta)
        cph, sph = np.cos(self._phi), np.sin(self._phi)
        st, ct = np.sin(theta), np.cos(theta)
        b = P.LA * np.stack([-st * cph, -st * sph, -ct], axis=-1)
        return s, b, np.einsum("nij,nij->ni", s, b)

    def jacobian(self, theta: np.ndarray) -> np.ndarray:
        """J with p' = J theta', (N, 3, 3)."""
        theta = np.atleast_2d(theta)
        p = self.forward_kinematics(theta)
        s, _, d = self._S_D(p, theta)
        return np.linalg.solve(s, d[:, :, None] * np.eye(3)[None])

    # --- dynamics ---------------------------------------------------------------------------
    def inverse_dynamics(self, theta, dtheta, ddtheta) -> np.ndarray:
        """tau (N, 3) for joint positions, velocities and accelerations (N, 3)."""
        P = self.params
        theta, dtheta, ddtheta = (np.atleast_2d(np.asarray(a, float)) for a in (theta, dtheta, ddtheta))
        p = self.forward_kinematics(theta)
        s, b, d = self._S_D(p, theta)
        J = np.linalg.solve(s, d[:, :, None] * np.eye(3)[None])
        # p'' = J theta'' + J' theta'; J' theta' from differentiating s_i^T (p' - b_i theta_i') = 0
        pd = np.einsum("nij,nj->ni", J, dtheta)
        sd = pd[:, None, :] - b * dtheta[..., None]  # ds_i/dt
        db = self._db(theta) * dtheta[..., None]  # db_i/dt
        # s_i^T p'' = s_i^T b_i th_i'' + s_i^T db_i th_i' - |ds_i/dt|^2
        rhs = d * ddtheta + np.einsum("nij,nij->ni", s, db) * dtheta - (sd**2).sum(-1)
        pdd = np.linalg.solve(s, rhs[..., None])[..., 0]
        JT_f = np.einsum("nji,nj->ni", J, P.m_nt * (pdd + GRAVITY * np.array([0, 0, 1.0])))
        return P.I_b * ddtheta - GRAVITY * P.k_G * np.cos(theta) + JT_f

    def _db(self, theta):
        """d b_i / d theta_i, (N, 3, 3)."""
        P = self.params
        cph, sph = np.cos(self._phi), np.sin(self._phi)
        st, ct = np.sin(theta), np.cos(theta)
        return P.LA * np.stack([-ct * cph, -ct * sph, st], axis=-1)

    def energy(self, theta, dtheta) -> tuple[np.ndarray, np.ndarray]:
        """Kinetic and potential energy of the lumped model, each (N,)."""
        P = self.params
        theta, dtheta = np.atleast_2d(theta), np.atleast_2d(dtheta)
        p = self.forward_kinematics(theta)
        pd = np.einsum("nij,nj->ni", self.jacobian(theta), dtheta)
        T = 0.5 * P.I_b * (dtheta**2).sum(1) + 0.5 * P.m_nt * (pd**2).sum(1)
        V = -GRAVITY * P.k_G * np.sin(theta).sum(1) + P.m_nt * GRAVITY * p[:, 2]
        return T, V

    def path_dynamics(self, p, dp, ddp, s=None, dddp=None) -> PathDynamics:
        P = self.params
        q = self.inverse_kinematics(p)
        sv, b, d = self._S_D(p, q)  # s_i, b_i, s_i^T b_i
        # per arm: s_i^T (p' - b_i q_i') = 0  ->  q_i' = s_i^T p' / s_i^T b_i
        dq = np.einsum("nij,nj->ni", sv, dp) / d
        ds = dp[:, None, :] - b * dq[..., None]  # d s_i / ds
        db = self._db(q) * dq[..., None]
        ddq = ((ds**2).sum(-1) + np.einsum("nij,nj->ni", sv, ddp)
               - np.einsum("nij,nij->ni", sv, db) * dq) / d
        # J^T v = D S^-T v for the three vectors p', p'', e_z at once
        ez = np.broadcast_to(np.array([0.0, 0.0, 1.0]), dp.shape)
        V = np.stack([dp, ddp, ez], axis=-1)  # (N, 3, 3)
        JTV = d[..., None] * np.linalg.solve(np.swapaxes(sv, 1, 2), V)
        m = P.I_b * dq + P.m_nt * JTV[..., 0]
        c = P.I_b * ddq + P.m_nt * JTV[..., 1]
        g = -GRAVITY * P.k_G * np.cos(q) + P.m_nt * GRAVITY * JTV[..., 2]
        if s is None:
            s = np.full(len(p), np.nan)
        dddq = None if dddp is None else self._third(q, sv, b, d=d, dp=dp, ddp=ddp, dddp=dddp, dq=dq,
                                                          ddq=ddq)
        return PathDynamics(s=np.asarray(s, float), q=q, dq=dq, ddq=ddq, m=m, c=c, g=g, dddq=dddq)

    def _third(self, q, sv, b, *, d, dp, ddp, dddp, dq, ddq):
        """q''' per arm, from differentiating |s_i|^2 = LB^2 three times along the path:
        s_i . s_i''' + 3 s_i' . s_i'' = 0 with s_i' = p' - b_i q_i',
        s_i'' = p'' - b_i q_i'' - b_i,q q_i'^2 and, since b_i,qq = -b_i,
        s_i''' = p''' - b_i q''' - 3 b_i,q q_i' q_i'' + b_i q_i'^3."""
        db = self._db(q)  # d b_i / d q_i
        s1 = dp[:, None, :] - b * dq[..., None]
        s2 = ddp[:, None, :] - b * ddq[..., None] - db * (dq**2)[..., None]
        sp3 = np.einsum("nij,nj->ni", sv, dddp)
        sdb = np.einsum("nij,nij->ni", sv, db)
        return (sp3 - 3 * dq * ddq * sdb + 3 * (s1 * s2).sum(-1)) / d + dq**3

    # floors of the normalised measures below: the random corpus keeps them, user paths must too
    MIN_DET_D = 0.15  # |det D|: an arm and its forearm aligned (the workspace boundary)
    MIN_DET_S = 0.20  # |det S|: coplanar forearms

    def singularity_margins(self, p: np.ndarray) -> dict[str, tuple[np.ndarray, float]]:
        det_d, det_s = self.singularity_measures(p)
        return {"|det D| (arm and forearm aligned)": (det_d, self.MIN_DET_D),
                "|det S| (forearms coplanar)": (det_s, self.MIN_DET_S)}

    def singularity_measures(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Normalised |det D| and |det S| (1 = far from singular), each (N,)."""
        P = self.params
        q = self.inverse_kinematics(p)
        sv, _, d = self._S_D(p, q)
        detD = np.abs(np.prod(d, axis=1)) / (P.LA * P.LB) ** 3
        detS = np.abs(np.linalg.det(sv)) / P.LB**3
        return detD, detS
