#pragma once
// Delta robot kinematics and Codourey's simplified dynamics (docs/design.md §3-4, paper §4).
//
// Conventions (docs/design.md §3): world frame at the base centre, z up, gravity (0,0,-g).
// Arm i sits at azimuth phi_i = (i-1)*120 deg, u_i = (cos phi_i, sin phi_i, 0).
// q_i = 0: upper arm horizontal pointing outward; q_i > 0 lowers the elbow.
//   E_i = R u_i + L_A (cos q_i u_i - sin q_i e_z),  P_i = x + r u_i,  |P_i - E_i| = L_B.
// tau_i is the joint-side torque (after the gearbox) acting to increase q_i. Everything is SI, joint side.
//
// Model/data split: DeltaModel is immutable after construction and may be shared between threads;
// every evaluation writes into its own DeltaData. No function here allocates.

#include <Eigen/Core>
#include <array>
#include <optional>
#include <string>

namespace deltatune {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

/// Geometric and inertial parameters (paper Table 1 plus the docs/design.md §4 resolutions). SI units.
struct DeltaParams {
  double base_radius = 0.165;        ///< R [m], distance base centre -> motor axis, > 0
  double plate_radius = 0.035;       ///< r [m], distance plate centre -> forearm joint, >= 0, < R
  double upper_arm_length = 0.205;   ///< L_A [m], > 0 (docs/design.md §4: swapped reading of Table 1)
  double forearm_length = 0.380;     ///< L_B [m], > 0
  double plate_mass = 0.042;         ///< m_n [kg], >= 0
  double upper_arm_mass = 0.098;     ///< m_br [kg], > 0
  double forearm_mass = 0.028;       ///< m_fb [kg] per arm (parallelogram pair), >= 0
  double elbow_mass = 0.015;         ///< m_c [kg], >= 0
  double forearm_split = 2.0 / 3.0;  ///< rho [-], fraction of m_fb lumped at the elbow, in [0, 1]
  std::optional<double> upper_arm_inertia;  ///< I_arm [kg m^2] about the motor axis; default m_br L_A^2 / 3
  double motor_inertia = 1.7e-6;     ///< I_m [kg m^2], motor side (reflected as I_m r_g^2)
  double gear_ratio = 12.0;          ///< r_g [-], tau_joint = r_g tau_motor, > 0
  double payload = 0.0;              ///< [kg] carried by the plate, >= 0
  double gravity = 9.81;             ///< g [m/s^2], >= 0

  /// Returns false and fills *error (naming the key) when a value is out of its range.
  bool is_valid(std::string* error) const;
};

/// Outcome of a kinematic evaluation. Never NaN: a failed evaluation says why.
enum class KinStatus { ok, unreachable, serial_singular, parallel_singular };
const char* to_string(KinStatus s);

class DeltaModel {
 public:
  /// Throws std::invalid_argument naming the offending key when params.is_valid fails.
  explicit DeltaModel(const DeltaParams& params);

  const DeltaParams& params() const { return p_; }
  const Vec3& u(int i) const { return u_[i]; }   ///< radial unit vector of arm i
  double R() const { return p_.base_radius; }
  double r() const { return p_.plate_radius; }
  double L_A() const { return p_.upper_arm_length; }
  double L_B() const { return p_.forearm_length; }
  double I_b() const { return I_b_; }     ///< I_m r_g^2 + I_arm + (m_c + rho m_fb) L_A^2 [kg m^2]
  double m_nt() const { return m_nt_; }   ///< m_n + payload + 3 (1 - rho) m_fb [kg]
  /// Arm gravity lever k_b = (m_br/2 + m_c + rho m_fb) g L_A [N m]: G_b,i = -k_b cos q_i.
  double arm_gravity_lever() const { return k_b_; }
  double gravity() const { return p_.gravity; }

  /// Thresholds below which the model reports a singularity (dimensionless, see delta_model.cpp).
  static constexpr double kParallelSingularTol = 1e-3;
  static constexpr double kSerialSingularTol = 1e-3;

 private:
  DeltaParams p_;
  std::array<Vec3, 3> u_;
  double I_b_ = 0, m_nt_ = 0, k_b_ = 0;
};

/// Everything one evaluation at (q, qdot) computes. Create once per thread / simulation.
struct DeltaData {
  Vec3 x = Vec3::Zero();      ///< plate position [m]
  Vec3 xdot = Vec3::Zero();   ///< plate velocity [m/s]
  Mat3 A = Mat3::Zero();      ///< rows s_i^T
  Mat3 B = Mat3::Zero();      ///< diag(s_i^T b_i)
  Mat3 J = Mat3::Zero();      ///< A^-1 B, xdot = J qdot [m/rad]
  Mat3 Jdot = Mat3::Zero();   ///< A^-1 (Bdot - Adot J)
  Mat3 M = Mat3::Zero();      ///< I_b I + m_nt J^T J [kg m^2]
  Mat3 C = Mat3::Zero();      ///< m_nt J^T Jdot [kg m^2/s]
  Vec3 G = Vec3::Zero();      ///< -k_b cos q + m_nt g J^T e_z [N m]
  std::array<Vec3, 3> E{};    ///< elbow positions
  std::array<Vec3, 3> s{};    ///< forearm vectors P_i - E_i
  std::array<Vec3, 3> b{};    ///< dE_i/dq_i
  double parallel_index = 0;  ///< |det| of A with rows normalised by L_B, in [0, 1]; 0 = parallel singular
  double serial_index = 0;    ///< min_i |s_i^T b_i| / (L_A L_B), in [0, 1]; 0 = serial singular
  KinStatus status = KinStatus::ok;
};

/// Inverse kinematics, elbow-out branch (larger radial elbow coordinate). Writes q only on success.
KinStatus inverse_kinematics(const DeltaModel& model, const Vec3& x, Vec3& q);

/// Forward kinematics by three-sphere intersection, plate below the elbows. Writes x only on success.
KinStatus forward_kinematics(const DeltaModel& model, const Vec3& q, Vec3& x);

/// FK, A, B, J, xdot, Jdot at (q, qdot). data.status says whether J is usable.
KinStatus compute_kinematics(const DeltaModel& model, DeltaData& data, const Vec3& q, const Vec3& qdot);

/// compute_kinematics plus M, C, G (docs/design.md §4). All share the same intermediates.
KinStatus compute_dynamics(const DeltaModel& model, DeltaData& data, const Vec3& q, const Vec3& qdot);

/// q_ddot = M^-1 (tau - C qdot - G), dynamics (1) with w folded into tau. Call after compute_dynamics.
Vec3 forward_dynamics(const DeltaData& data, const Vec3& qdot, const Vec3& tau);

/// tau = M q_ddot + C qdot + G. Call after compute_dynamics.
Vec3 inverse_dynamics(const DeltaData& data, const Vec3& qdot, const Vec3& qddot);

/// The configuration-dependent pieces of (1), without forming J, Jdot or C as matrices: the hot-loop path.
/// They depend on the geometry only, so one evaluation serves every model with the same geometry (the plant
/// and the nominal model differ only in masses): M = I_b I + m_nt J^T J, h = C qdot + G
/// = -k_b cos q + m_nt J^T (Jdot qdot + g e_z).
struct DynamicsTerms {
  Vec3 x = Vec3::Zero();         ///< plate position [m]
  Mat3 JtJ = Mat3::Zero();       ///< J^T J [m^2/rad^2]
  Vec3 Jt_Jdot_qdot = Vec3::Zero();  ///< J^T Jdot qdot [m^2/s^2 per rad]
  Vec3 Jt_ez = Vec3::Zero();     ///< J^T e_z [m/rad]
  Vec3 cos_q = Vec3::Zero();
  KinStatus status = KinStatus::ok;
  /// M and h = C qdot + G for a model with this geometry.
  void assemble(const DeltaModel& model, Mat3& M, Vec3& h) const;
  /// M qddot + C qdot + G for a model with this geometry, without forming M:
  /// I_b qddot + m_nt (J^T J qddot + J^T Jdot qdot + g J^T e_z) - k_b cos q.
  Vec3 torque(const DeltaModel& model, const Vec3& qddot) const;
};
/// Computes the terms with Jdot qdot = A^-1 (Bdot qdot - Adot xdot) formed as a vector (docs/design.md §4).
/// Tested against compute_dynamics.
KinStatus dynamics_terms(const DeltaModel& model, const Vec3& q, const Vec3& qdot, DynamicsTerms& out);

/// Kinetic energy 1/2 qdot^T M qdot [J] (after compute_dynamics) and potential energy U(q) with G = dU/dq [J].
double kinetic_energy(const DeltaData& data, const Vec3& qdot);
double potential_energy(const DeltaModel& model, const DeltaData& data, const Vec3& q);

/// 2-norm condition number of J (singular-value ratio). Not for the hot loop.
double condition_number(const Mat3& J);

/// Induced 2-norm ||A|| = sqrt(lambda_max(A^T A)) as the paper defines it.
double spectral_norm(const Mat3& A);

}  // namespace deltatune
