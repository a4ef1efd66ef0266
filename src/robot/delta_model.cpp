#include <deltatune/robot/delta_model.hpp>
#include <deltatune/robot/sincos.hpp>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <cmath>
#include <stdexcept>

namespace deltatune {

namespace {
const Vec3 kEz(0.0, 0.0, 1.0);

bool positive(double v) { return std::isfinite(v) && v > 0.0; }
bool non_negative(double v) { return std::isfinite(v) && v >= 0.0; }

// Plate position from the three sphere centres c_i = E_i - r u_i: the plate point x lies at distance L_B from
// every c_i. Subtracting sphere 1 from spheres 2 and 3 gives two planes whose intersection line x0 + t n meets
// sphere 1 in at most two points; the plate hangs below (smaller z).
KinStatus plate_from_centres(const DeltaModel& m, const Vec3& c1, const Vec3& c2, const Vec3& c3, Vec3& x) {
  const Vec3 a = c2 - c1, b = c3 - c1;
  const Vec3 n = a.cross(b);
  const double nn = n.squaredNorm();
  if (!(nn > 1e-24)) return KinStatus::unreachable;
  // x0 is the point of the line closest to c1: (x0 - c1) . a = |a|^2/2, (x0 - c1) . b = |b|^2/2, (x0 - c1) . n = 0.
  // 1/nn once, ahead of the cross products that need it: two dependent divisions less on the hot path.
  const double inv_nn = 1.0 / nn;
  const double ha = 0.5 * a.squaredNorm(), hb = 0.5 * b.squaredNorm();
  const Vec3 d = (ha * b.cross(n) + hb * n.cross(a)) * inv_nn;  // x0 - c1
  const double L_B = m.L_B();
  const double rad = L_B * L_B - d.squaredNorm();
  if (rad < 0.0) return KinStatus::unreachable;
  const double t = std::sqrt(rad * inv_nn);
  // The lower of c1 + d +- t n: the sign that makes t n_z negative.
  x = c1 + d + (n.z() < 0.0 ? t : -t) * n;
  return KinStatus::ok;
}

KinStatus plate_from_elbows(const DeltaModel& m, const std::array<Vec3, 3>& E, Vec3& x) {
  return plate_from_centres(m, E[0] - m.r() * m.u(0), E[1] - m.r() * m.u(1), E[2] - m.r() * m.u(2), x);
}

void elbows(const DeltaModel& m, const Vec3& q, std::array<Vec3, 3>& E, std::array<Vec3, 3>* b,
            Vec3* cq, Vec3* sq) {
  for (int i = 0; i < 3; ++i) {
    double s, c;
    sin_cos(q[i], s, c);
    E[i] = m.R() * m.u(i) + m.L_A() * (c * m.u(i) - s * kEz);
    if (b) (*b)[i] = m.L_A() * (-s * m.u(i) - c * kEz);
    if (cq) (*cq)[i] = c;
    if (sq) (*sq)[i] = s;
  }
}
}  // namespace

const char* to_string(KinStatus s) {
  switch (s) {
    case KinStatus::ok: return "ok";
    case KinStatus::unreachable: return "unreachable";
    case KinStatus::serial_singular: return "serial singularity";
    case KinStatus::parallel_singular: return "parallel singularity";
  }
  return "unknown";
}

bool DeltaParams::is_valid(std::string* error) const {
  auto fail = [&](const char* key, const char* expected, double v) {
    if (error) *error = std::string(key) + " = " + std::to_string(v) + ": expected " + expected;
    return false;
  };
  if (!positive(base_radius)) return fail("base_radius", "a length > 0 m", base_radius);
  if (!non_negative(plate_radius)) return fail("plate_radius", "a length >= 0 m", plate_radius);
  if (plate_radius >= base_radius) return fail("plate_radius", "less than base_radius", plate_radius);
  if (!positive(upper_arm_length)) return fail("upper_arm_length", "a length > 0 m", upper_arm_length);
  if (!positive(forearm_length)) return fail("forearm_length", "a length > 0 m", forearm_length);
  // >= 0: a massless plate (with massless forearms) is the C = 0 limit the theorem tests use;
  // M = I_b I + m_nt J^T J stays positive definite through I_b.
  if (!non_negative(plate_mass)) return fail("plate_mass", "a mass >= 0 kg", plate_mass);
  if (!positive(upper_arm_mass)) return fail("upper_arm_mass", "a mass > 0 kg", upper_arm_mass);
  if (!non_negative(forearm_mass)) return fail("forearm_mass", "a mass >= 0 kg", forearm_mass);
  if (!non_negative(elbow_mass)) return fail("elbow_mass", "a mass >= 0 kg", elbow_mass);
  if (!(forearm_split >= 0.0 && forearm_split <= 1.0))
    return fail("forearm_split", "a fraction in [0, 1]", forearm_split);
  if (upper_arm_inertia && !non_negative(*upper_arm_inertia))
    return fail("upper_arm_inertia", "an inertia >= 0 kg m^2", *upper_arm_inertia);
  if (!non_negative(motor_inertia)) return fail("motor_inertia", "an inertia >= 0 kg m^2", motor_inertia);
  if (!positive(gear_ratio)) return fail("gear_ratio", "a ratio > 0", gear_ratio);
  if (!non_negative(payload)) return fail("payload", "a mass >= 0 kg", payload);
  if (!non_negative(gravity)) return fail("gravity", "an acceleration >= 0 m/s^2", gravity);
  return true;
}

DeltaModel::DeltaModel(const DeltaParams& params) : p_(params) {
  std::string err;
  if (!p_.is_valid(&err)) throw std::invalid_argument("robot." + err);
  for (int i = 0; i < 3; ++i) {
    const double phi = i * 2.0 * M_PI / 3.0;
    u_[i] = Vec3(std::cos(phi), std::sin(phi), 0.0);
  }
  const double LA = p_.upper_arm_length, rho = p_.forearm_split;
  const double I_arm = p_.upper_arm_inertia.value_or(p_.upper_arm_mass * LA * LA / 3.0);
  I_b_ = p_.motor_inertia * p_.gear_ratio * p_.gear_ratio + I_arm + (p_.elbow_mass + rho * p_.forearm_mass) * LA * LA;
  m_nt_ = p_.plate_mass + p_.payload + 3.0 * (1.0 - rho) * p_.forearm_mass;
  k_b_ = (0.5 * p_.upper_arm_mass + p_.elbow_mass + rho * p_.forearm_mass) * p_.gravity * LA;
}

KinStatus inverse_kinematics(const DeltaModel& m, const Vec3& x, Vec3& q) {
  // Arm i in its own (u, v, z) frame: p = x - (R - r) u_i. The closure |p - L_A (cos q, 0, -sin q)| = L_B
  // reduces to p_u cos q - p_z sin q = K with K = (|p|^2 + L_A^2 - L_B^2) / (2 L_A), i.e.
  // rho cos(q - theta) = K with rho = hypot(p_u, p_z), theta = atan2(-p_z, p_u).
  Vec3 out;
  for (int i = 0; i < 3; ++i) {
    const Vec3 p = x - (m.R() - m.r()) * m.u(i);
    const double pu = p.dot(m.u(i)), pz = p.z();
    const double K = (p.squaredNorm() + m.L_A() * m.L_A() - m.L_B() * m.L_B()) / (2.0 * m.L_A());
    const double rho = std::hypot(pu, pz);
    if (!(rho > 0.0) || std::abs(K) > rho) return KinStatus::unreachable;
    const double theta = std::atan2(-pz, pu);
    const double gamma = std::acos(K / rho);
    const double qa = theta + gamma, qb = theta - gamma;
    // Elbow out: larger radial elbow coordinate R + L_A cos q.
    out[i] = std::cos(qa) >= std::cos(qb) ? qa : qb;
    out[i] = std::remainder(out[i], 2.0 * M_PI);
  }
  q = out;
  return KinStatus::ok;
}

KinStatus forward_kinematics(const DeltaModel& m, const Vec3& q, Vec3& x) {
  std::array<Vec3, 3> E;
  elbows(m, q, E, nullptr, nullptr, nullptr);
  return plate_from_elbows(m, E, x);
}

KinStatus compute_kinematics(const DeltaModel& m, DeltaData& d, const Vec3& q, const Vec3& qdot) {
  Vec3 cq, sq;
  elbows(m, q, d.E, &d.b, &cq, &sq);
  d.status = plate_from_elbows(m, d.E, d.x);
  if (d.status != KinStatus::ok) {
    d.J.setZero();
    d.Jdot.setZero();
    d.xdot.setZero();
    d.parallel_index = d.serial_index = 0.0;
    return d.status;
  }
  d.B.setZero();
  double serial = 1.0;
  for (int i = 0; i < 3; ++i) {
    d.s[i] = d.x + m.r() * m.u(i) - d.E[i];
    d.A.row(i) = d.s[i].transpose();
    d.B(i, i) = d.s[i].dot(d.b[i]);
    serial = std::min(serial, std::abs(d.B(i, i)) / (m.L_A() * m.L_B()));
  }
  const double LB = m.L_B();
  d.parallel_index = std::abs(d.A.determinant()) / (LB * LB * LB);
  d.serial_index = serial;
  if (d.parallel_index < DeltaModel::kParallelSingularTol) d.status = KinStatus::parallel_singular;
  else if (d.serial_index < DeltaModel::kSerialSingularTol) d.status = KinStatus::serial_singular;
  if (d.status == KinStatus::parallel_singular) {
    d.J.setZero();
    d.Jdot.setZero();
    d.xdot.setZero();
    return d.status;
  }
  // J = A^-1 B; Jdot = A^-1 (Bdot - Adot J), with sdot_i = xdot - b_i qdot_i and
  // Bdot_ii = sdot_i^T b_i + s_i^T bdot_i, bdot_i = L_A (-cos q_i u_i + sin q_i e_z) qdot_i (docs/design.md §4).
  const Mat3 Ainv = d.A.inverse();
  d.J = Ainv * d.B;
  d.xdot = d.J * qdot;
  Mat3 Adot, Bdot = Mat3::Zero();
  for (int i = 0; i < 3; ++i) {
    const Vec3 sdot = d.xdot - d.b[i] * qdot[i];
    const Vec3 bdot = m.L_A() * (-cq[i] * m.u(i) + sq[i] * kEz) * qdot[i];
    Adot.row(i) = sdot.transpose();
    Bdot(i, i) = sdot.dot(d.b[i]) + d.s[i].dot(bdot);
  }
  d.Jdot = Ainv * (Bdot - Adot * d.J);
  return d.status;
}

KinStatus compute_dynamics(const DeltaModel& m, DeltaData& d, const Vec3& q, const Vec3& qdot) {
  const KinStatus st = compute_kinematics(m, d, q, qdot);
  if (st == KinStatus::unreachable || st == KinStatus::parallel_singular) {
    d.M = m.I_b() * Mat3::Identity();
    d.C.setZero();
    d.G.setZero();
    return st;
  }
  // M = I_b I + m_nt J^T J,  C = m_nt J^T Jdot,  G = -k_b cos q + m_nt g J^T e_z (docs/design.md §4, paper §4).
  const Mat3 Jt = d.J.transpose();
  d.M.noalias() = m.m_nt() * Jt * d.J;
  d.M.diagonal().array() += m.I_b();
  d.C.noalias() = m.m_nt() * Jt * d.Jdot;
  for (int i = 0; i < 3; ++i) d.G[i] = -m.arm_gravity_lever() * std::cos(q[i]);
  d.G.noalias() += m.m_nt() * m.gravity() * Jt.col(2);
  return st;
}

KinStatus dynamics_terms(const DeltaModel& m, const Vec3& q, const Vec3& qd, DynamicsTerms& out) {
  const double LA = m.L_A(), LB = m.L_B();
  // Per arm, written out because u_i has no z component: the sphere centre of FK c_i = E_i - r u_i
  // = (R - r + L_A cos q_i) u_i - L_A sin q_i e_z, and b_i = dE_i/dq_i = L_A (-sin q_i u_i - cos q_i e_z)
  // (docs/design.md §4).
  std::array<Vec3, 3> c, b;
  Vec3 cq, sq;
  for (int i = 0; i < 3; ++i) {
    sin_cos(q[i], sq[i], cq[i]);
    const Vec3& u = m.u(i);
    const double radial = (m.R() - m.r()) + LA * cq[i], lever = LA * sq[i];
    c[i] = Vec3(radial * u.x(), radial * u.y(), -lever);
    b[i] = Vec3(-lever * u.x(), -lever * u.y(), -LA * cq[i]);
  }
  out.status = plate_from_centres(m, c[0], c[1], c[2], out.x);
  if (out.status != KinStatus::ok) return out.status;
  // s_i = P_i - E_i = x - c_i, the rows of A; B = diag(s_i^T b_i).
  std::array<Vec3, 3> s;
  Vec3 Bd;
  for (int i = 0; i < 3; ++i) {
    s[i] = out.x - c[i];
    Bd[i] = s[i].dot(b[i]);
  }
  // A^-1 = adj(A) / det A, and the columns of adj(A) are k_0 = s_1 x s_2, k_1 = s_2 x s_0, k_2 = s_0 x s_1.
  const std::array<Vec3, 3> k{s[1].cross(s[2]), s[2].cross(s[0]), s[0].cross(s[1])};
  const double det = s[0].dot(k[0]);
  // The singularity tests of compute_kinematics (|det A| / L_B^3 and min |s_i^T b_i| / (L_A L_B) against their
  // tolerances) with the scales moved to the right-hand side: no divisions competing with 1 / det below.
  if (std::abs(det) < DeltaModel::kParallelSingularTol * (LB * LB * LB))
    return out.status = KinStatus::parallel_singular;
  if (Bd.cwiseAbs().minCoeff() < DeltaModel::kSerialSingularTol * (LA * LB)) out.status = KinStatus::serial_singular;
  const double inv_det = 1.0 / det;
  // J = A^-1 B: column j is k_j s_j^T b_j / det.
  Mat3 J;
  for (int j = 0; j < 3; ++j) J.col(j) = k[j] * (Bd[j] * inv_det);
  // xdot = J qdot = adj(A) B qdot / det: the product with adj(A) does not wait for the division.
  const Vec3 xdot = (k[0] * (Bd[0] * qd[0]) + k[1] * (Bd[1] * qd[1]) + k[2] * (Bd[2] * qd[2])) * inv_det;
  // Jdot qdot = A^-1 (Bdot qdot - Adot xdot), row i of the bracket: (sdot_i . b_i + s_i . bdot_i) qdot_i - sdot_i .
  // xdot with sdot_i = xdot - b_i qdot_i and bdot_i = L_A (-cos q_i u_i + sin q_i e_z) qdot_i (docs/design.md §4).
  Vec3 r;
  for (int i = 0; i < 3; ++i) {
    const Vec3 sdot = xdot - b[i] * qd[i];
    const Vec3& u = m.u(i);
    const double s_bdot = LA * (sq[i] * s[i].z() - cq[i] * (s[i].x() * u.x() + s[i].y() * u.y())) * qd[i];
    r[i] = (sdot.dot(b[i]) + s_bdot) * qd[i] - sdot.dot(xdot);
  }
  const Vec3 Jdot_qd = (k[0] * r[0] + k[1] * r[1] + k[2] * r[2]) * inv_det;
  // J^T J is symmetric: six dot products of columns.
  for (int i = 0; i < 3; ++i)
    for (int j = i; j < 3; ++j) out.JtJ(i, j) = out.JtJ(j, i) = J.col(i).dot(J.col(j));
  out.Jt_Jdot_qdot.noalias() = J.transpose() * Jdot_qd;
  out.Jt_ez = J.row(2).transpose();
  out.cos_q = cq;
  return out.status;
}

void DynamicsTerms::assemble(const DeltaModel& m, Mat3& M, Vec3& h) const {
  M = m.m_nt() * JtJ;
  M.diagonal().array() += m.I_b();
  h = m.m_nt() * (Jt_Jdot_qdot + m.gravity() * Jt_ez) - m.arm_gravity_lever() * cos_q;
}

Vec3 DynamicsTerms::torque(const DeltaModel& m, const Vec3& qdd) const {
  return m.I_b() * qdd + m.m_nt() * (JtJ * qdd + Jt_Jdot_qdot + m.gravity() * Jt_ez) - m.arm_gravity_lever() * cos_q;
}

Vec3 forward_dynamics(const DeltaData& d, const Vec3& qdot, const Vec3& tau) {
  const Vec3 rhs = tau - d.C * qdot - d.G;
  return d.M.llt().solve(rhs);
}

Vec3 inverse_dynamics(const DeltaData& d, const Vec3& qdot, const Vec3& qddot) {
  return d.M * qddot + d.C * qdot + d.G;
}

double kinetic_energy(const DeltaData& d, const Vec3& qdot) { return 0.5 * qdot.dot(d.M * qdot); }

double potential_energy(const DeltaModel& m, const DeltaData& d, const Vec3& q) {
  // U = -k_b sum sin q_i + m_nt g z, so that dU/dq = -k_b cos q + m_nt g J^T e_z = G.
  double U = 0.0;
  for (int i = 0; i < 3; ++i) U -= m.arm_gravity_lever() * std::sin(q[i]);
  return U + m.m_nt() * m.gravity() * d.x.z();
}

double condition_number(const Mat3& J) {
  Eigen::JacobiSVD<Mat3> svd(J);
  const Vec3 sv = svd.singularValues();
  if (!(sv[2] > 0.0)) return std::numeric_limits<double>::infinity();
  return sv[0] / sv[2];
}

double spectral_norm(const Mat3& A) {
  Eigen::JacobiSVD<Mat3> svd(A);
  return svd.singularValues()[0];
}

}  // namespace deltatune
