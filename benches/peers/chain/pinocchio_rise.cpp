// pinocchio_rise: rise-pso's closed loop (RISE law, RK4 with the law at every stage, MRSE
// cost) on a robot read from a URDF, integrated with Pinocchio's ABA, one closed loop after
// another; a peer of `rise-pso bench` for benches/peers/chain/run.sh.
//
// The model is built as python/tests/urdf_oracle.py's `load` builds it: the serial chain from
// the root link to the tip link, moving joints off the chain locked at q = 0 by
// pinocchio::buildReducedModel, gravity (0, 0, -g), an armature per joint (model.armature,
// which pinocchio::aba adds to the articulated inertia; checked at start-up), the URDF's
// viscous damping b and Coulomb friction f, torque limits from the URDF's <limit effort>.
// The loop is urdf_oracle.py's `closed_loop` (src/sim/group/, src/model/rise.rs):
//
//   e1 = q_d - q, e2 = (qd_dot - qdot) + alpha1 e1,
//   tau = (ks + 1)(e2 - e2(0)) + nu,  nu_dot = (ks + 1) alpha2 e2 + beta1 sgn(e2),
//   applied torque clamp(tau, -L, L); qddot = aba(q, qdot, tau - b qdot - f sgn(qdot)),
//
// classic RK4 over the state (q, qdot, nu) with the law evaluated at every stage (references at
// t, t + h/2, t + h), MRSE = mean over i = 1..N of ||q_d(t_i) - q(t_i)||, +inf once a state
// component leaves the divergence bound (the run stops there, as rise-pso's does).
//
// Usage: pinocchio_rise --urdf FILE [--tip LINK] [options]; --help lists them. Prints one JSON
// object on stdout.

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/model.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/parsers/urdf.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <limits>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

using Eigen::VectorXd;
typedef pinocchio::Model Model;
typedef pinocchio::Data Data;

namespace {

const double INF = std::numeric_limits<double>::infinity();

// ------------------------------------------------------------------------------------------
// Command line

struct Options {
  std::string urdf;
  std::string tip;
  double armature = 0.0;
  double gravity = 9.81;
  double payload = 0.0;
  bool friction = true;
  double dt = 1e-3;
  long steps = -1;      // from --steps, else round(horizon / dt)
  double horizon = 2.0;
  double alpha1 = 5.0;
  std::string start = "zero";
  double bound = 1e6;
  std::string torque_limit = "urdf";  // urdf | none | a comma list
  std::vector<std::vector<double>> gains;
  std::string gains_file;
  long particles = -1;  // random gain sets (when no --gains / --gains-file)
  uint64_t seed = 1;
  double box_lo = 0.0, box_hi = 30.0;
  int threads = 1;
  int repeat = 1;
  int print_mrse = 8;
  std::string amplitude, frequency, phase, offset;  // desired-trajectory overrides
};

void usage() {
  std::cerr <<
      "pinocchio_rise --urdf FILE [--tip LINK] [--armature A] [--gravity G] [--payload KG]\n"
      "  [--no-friction] [--dt DT] [--steps N | --horizon T] [--alpha1 A] [--start zero|trajectory]\n"
      "  [--divergence-bound B] [--torque-limit urdf|none|L1,..,LN]\n"
      "  [--gains KS,B1,A2]... | [--gains-file CSV] | [--particles P --seed S --box LO,HI]\n"
      "  [--threads K] [--repeat R] [--print-mrse K]\n"
      "  [--amplitude A1,..] [--frequency ..] [--phase ..] [--offset ..]\n"
      "Defaults: armature 0, gravity 9.81, dt 1e-3, horizon 2 s, alpha1 5, start zero, torque\n"
      "limit the URDF's efforts, 256 gain sets uniform in [0,30]^3 from seed 1, 1 thread, 1 repeat,\n"
      "the default desired trajectory of rise-pso (src/model/chain_task.rs JointSinusoids::default_for).\n";
}

std::vector<double> parse_list(const std::string& s) {
  std::vector<double> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item.empty()) continue;
    char* end = nullptr;
    double v = std::strtod(item.c_str(), &end);
    if (end == item.c_str()) throw std::runtime_error("not a number: '" + item + "'");
    out.push_back(v);
  }
  return out;
}

Options parse_args(int argc, char** argv) {
  Options o;
  auto need = [&](int& i) -> std::string {
    if (i + 1 >= argc) throw std::runtime_error(std::string(argv[i]) + " needs a value");
    return argv[++i];
  };
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--help" || a == "-h") { usage(); std::exit(0); }
    else if (a == "--urdf") o.urdf = need(i);
    else if (a == "--tip") o.tip = need(i);
    else if (a == "--armature") o.armature = std::stod(need(i));
    else if (a == "--gravity") o.gravity = std::stod(need(i));
    else if (a == "--payload") o.payload = std::stod(need(i));
    else if (a == "--no-friction") o.friction = false;
    else if (a == "--dt") o.dt = std::stod(need(i));
    else if (a == "--steps") o.steps = std::stol(need(i));
    else if (a == "--horizon") o.horizon = std::stod(need(i));
    else if (a == "--alpha1") o.alpha1 = std::stod(need(i));
    else if (a == "--start") o.start = need(i);
    else if (a == "--divergence-bound") o.bound = std::stod(need(i));
    else if (a == "--torque-limit") o.torque_limit = need(i);
    else if (a == "--gains") {
      auto g = parse_list(need(i));
      if (g.size() != 3) throw std::runtime_error("--gains takes KS,BETA1,ALPHA2");
      o.gains.push_back(g);
    }
    else if (a == "--gains-file") o.gains_file = need(i);
    else if (a == "--particles") o.particles = std::stol(need(i));
    else if (a == "--seed") o.seed = std::stoull(need(i));
    else if (a == "--box") {
      auto b = parse_list(need(i));
      if (b.size() != 2) throw std::runtime_error("--box takes LO,HI");
      o.box_lo = b[0];
      o.box_hi = b[1];
    }
    else if (a == "--threads") o.threads = std::max(1, std::stoi(need(i)));
    else if (a == "--repeat") o.repeat = std::max(1, std::stoi(need(i)));
    else if (a == "--print-mrse") o.print_mrse = std::stoi(need(i));
    else if (a == "--amplitude") o.amplitude = need(i);
    else if (a == "--frequency") o.frequency = need(i);
    else if (a == "--phase") o.phase = need(i);
    else if (a == "--offset") o.offset = need(i);
    else throw std::runtime_error("unknown option " + a + " (see --help)");
  }
  if (o.urdf.empty()) throw std::runtime_error("--urdf FILE is required (see --help)");
  if (o.start != "zero" && o.start != "trajectory")
    throw std::runtime_error("--start is zero or trajectory");
  if (o.steps < 0) o.steps = std::lround(o.horizon / o.dt);
  if (o.steps <= 0) throw std::runtime_error("no steps");
  return o;
}

// Gain sets uniform in [lo, hi]^3: splitmix64, 53-bit doubles (this tool's own stream; not
// rise-pso bench's ChaCha8 one).
std::vector<std::vector<double>> random_gains(long n, uint64_t seed, double lo, double hi) {
  uint64_t s = seed;
  auto next = [&]() {
    uint64_t z = (s += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  };
  std::vector<std::vector<double>> g(n, std::vector<double>(3));
  for (auto& row : g)
    for (auto& x : row) x = lo + (hi - lo) * (double)(next() >> 11) * (1.0 / 9007199254740992.0);
  return g;
}

std::vector<std::vector<double>> read_gains_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read " + path);
  std::vector<std::vector<double>> g;
  std::string line;
  bool first = true;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    if (first) {
      first = false;
      if (line.find("ks") != std::string::npos) continue;  // header ks,beta1,alpha2
    }
    auto v = parse_list(line);
    if (v.size() < 3) throw std::runtime_error(path + ": a row needs ks,beta1,alpha2");
    v.resize(3);
    g.push_back(v);
  }
  return g;
}

// ------------------------------------------------------------------------------------------
// The model (urdf_oracle.load)

enum class Kind { Revolute, Continuous, Prismatic };

struct Robot {
  Model model;
  std::string name, tip;
  int n = 0;
  std::vector<std::string> joint_names;
  std::vector<Kind> kinds;
  std::vector<int> idx_q;  // where joint j's coordinates start in Pinocchio's configuration
  VectorXd b, f;           // viscous damping, Coulomb friction
  VectorXd lo, hi, effort; // position limits (+-inf for a continuous joint), <limit effort>
  bool has_continuous = false;
};

Robot load(const Options& o) {
  Model full;
  pinocchio::urdf::buildModel(o.urdf, full);
  Robot r;
  r.name = full.name;
  // The chain: the moving joints from the root to the tip link (urdf_oracle._chain_joints).
  std::vector<pinocchio::JointIndex> chain;
  if (!o.tip.empty()) {
    if (!full.existFrame(o.tip, pinocchio::BODY))
      throw std::runtime_error("no link '" + o.tip + "' in the URDF");
    const auto& frame = full.frames[full.getFrameId(o.tip, pinocchio::BODY)];
    for (auto j = frame.parentJoint; j != 0; j = full.parents[j]) chain.push_back(j);
    std::reverse(chain.begin(), chain.end());
    r.tip = o.tip;
  } else {
    const int n = full.njoints - 1;
    if (n == 0) throw std::runtime_error("the URDF has no moving joint");
    for (int j = 2; j <= n; ++j)
      if ((int)full.parents[j] != j - 1)
        throw std::runtime_error("the moving joints do not form one chain: give --tip");
    for (int j = 1; j <= n; ++j) chain.push_back(j);
    for (const auto& fr : full.frames)
      if (fr.type == pinocchio::BODY && (int)fr.parentJoint == n &&
          fr.parentFrame == full.getFrameId(full.names[n], pinocchio::JOINT)) {
        r.tip = fr.name;
        break;
      }
  }
  std::set<pinocchio::JointIndex> on_chain(chain.begin(), chain.end());
  std::vector<pinocchio::JointIndex> lock;
  for (pinocchio::JointIndex j = 1; j < (pinocchio::JointIndex)full.njoints; ++j)
    if (!on_chain.count(j)) lock.push_back(j);
  if (!lock.empty()) {
    // urdf_oracle.configuration(full, zeros): q = 0 per joint, (cos 0, sin 0) for a continuous one.
    VectorXd q0 = VectorXd::Zero(full.nq);
    for (int j = 1; j < full.njoints; ++j)
      if (full.joints[j].nq() == 2 && full.joints[j].nv() == 1) q0[full.joints[j].idx_q()] = 1.0;
    pinocchio::buildReducedModel(full, lock, q0, r.model);
  } else {
    r.model = full;
  }
  Model& m = r.model;
  r.n = m.nv;
  const int n = r.n;
  r.b = VectorXd::Zero(n);
  r.f = VectorXd::Zero(n);
  r.lo = VectorXd::Constant(n, -INF);
  r.hi = VectorXd::Constant(n, INF);
  r.effort = VectorXd::Zero(n);
  for (int j = 1; j < m.njoints; ++j) {
    const auto& jm = m.joints[j];
    if (jm.nv() != 1) throw std::runtime_error("joint '" + m.names[j] + "' is not 1-DOF");
    const int v = jm.idx_v();
    r.joint_names.push_back(m.names[j]);
    r.idx_q.push_back(jm.idx_q());
    const std::string sn = jm.shortname();
    Kind k;
    if (jm.nq() == 2) { k = Kind::Continuous; r.has_continuous = true; }
    else if (sn.rfind("JointModelP", 0) == 0) k = Kind::Prismatic;
    else k = Kind::Revolute;
    r.kinds.push_back(k);
    if (jm.nq() == 1) {
      r.lo[v] = m.lowerPositionLimit[jm.idx_q()];
      r.hi[v] = m.upperPositionLimit[jm.idx_q()];
    }
    r.effort[v] = m.upperEffortLimit[v];
    if (o.friction) {
      // By name from the full model, as the oracle does.
      const auto jf = full.getJointId(m.names[j]);
      const int vf = full.joints[jf].idx_v();
      r.b[v] = full.damping[vf];
      r.f[v] = full.upperDryFrictionLimit[vf];
    }
  }
  m.gravity = pinocchio::Motion(Eigen::Vector3d(0.0, 0.0, -o.gravity), Eigen::Vector3d::Zero());
  m.armature = VectorXd::Constant(n, o.armature);
  if (o.payload != 0.0) {
    const auto& frame = m.frames[m.getFrameId(r.tip, pinocchio::BODY)];
    pinocchio::Inertia point(o.payload, Eigen::Vector3d::Zero(), Eigen::Matrix3d::Zero());
    m.inertias[frame.parentJoint] = m.inertias[frame.parentJoint] + frame.placement.act(point);
  }
  return r;
}

// Does aba use model.armature (qddot = (M + diag(a))^-1 (tau - h))? Checked on the robot.
double aba_armature_check(const Robot& r) {
  const Model& m = r.model;
  Data d(m);
  const int n = r.n;
  VectorXd q(n), v(n), tau(n);
  for (int j = 0; j < n; ++j) {
    q[j] = 0.3 + 0.1 * j;
    v[j] = 0.5 - 0.2 * j;
    tau[j] = 1.0 + 0.5 * j;
  }
  VectorXd qp(m.nq);
  for (int j = 0; j < n; ++j) {
    if (r.kinds[j] == Kind::Continuous) {
      qp[r.idx_q[j]] = std::cos(q[j]);
      qp[r.idx_q[j] + 1] = std::sin(q[j]);
    } else {
      qp[r.idx_q[j]] = q[j];
    }
  }
  Model m0 = m;
  m0.armature.setZero();
  Data d0(m0);
  pinocchio::crba(m0, d0, qp);
  Eigen::MatrixXd M = d0.M.triangularView<Eigen::Upper>();
  M.triangularView<Eigen::StrictlyLower>() = M.transpose().triangularView<Eigen::StrictlyLower>();
  M.diagonal() += m.armature;
  VectorXd h = pinocchio::nonLinearEffects(m0, d0, qp, v);
  VectorXd want = M.ldlt().solve(tau - h);
  VectorXd got = pinocchio::aba(m, d, qp, v, tau);
  return (got - want).norm() / std::max(want.norm(), 1.0);
}

// ------------------------------------------------------------------------------------------
// The desired trajectory: q_d,j = offset_j + amplitude_j sin(frequency_j t + phase_j)

struct Desired {
  VectorXd amp, freq, phase, off;
};

// rise-pso's default (src/model/chain_task.rs JointSinusoids::default_for): c = 0 and
// A = min(cap, 0.4 min(hi, -lo)) when lo < 0 < hi, else c = (lo + hi)/2 and
// A = min(cap, 0.2 (hi - lo)); without limits c = 0, A = cap; cap 0.5 (0.05 prismatic).
Desired default_desired(const Robot& r) {
  const int n = r.n;
  Desired d{VectorXd::Zero(n), VectorXd::Ones(n), VectorXd::Zero(n), VectorXd::Zero(n)};
  for (int j = 0; j < n; ++j) {
    const double cap = r.kinds[j] == Kind::Prismatic ? 0.05 : 0.5;
    const double lo = r.lo[j], hi = r.hi[j];
    const bool limited = r.kinds[j] != Kind::Continuous && std::isfinite(lo) && std::isfinite(hi);
    if (limited && lo < 0.0 && 0.0 < hi) {
      d.amp[j] = std::min(cap, 0.4 * std::min(hi, -lo));
    } else if (limited && lo < hi) {
      d.off[j] = 0.5 * (lo + hi);
      d.amp[j] = std::min(cap, 0.2 * (hi - lo));
    } else {
      d.amp[j] = cap;
    }
  }
  return d;
}

void override_list(VectorXd& v, const std::string& s, const char* what) {
  if (s.empty()) return;
  auto x = parse_list(s);
  if (x.size() == 1) x.assign(v.size(), x[0]);
  if ((long)x.size() != v.size())
    throw std::runtime_error(std::string("--") + what + ": one value or one per joint");
  for (int j = 0; j < v.size(); ++j) v[j] = x[j];
}

// ------------------------------------------------------------------------------------------
// The closed loop (urdf_oracle.closed_loop, kind rise, no disturbance)

inline double sgn(double x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0); }

struct Loop {
  const Robot& r;
  const Desired& des;
  VectorXd limit;  // +inf: no limit on that joint
  double dt, alpha1, bound;
  long steps;
  bool start_zero;
};

// One worker's buffers: Pinocchio's Data and the RK4 stage vectors.
struct Worker {
  Data data;
  VectorXd qp, q, v, nu, qs, vs, nus, tau, rate, rhs;
  VectorXd k1q, k1v, k1n, k2q, k2v, k2n, k3q, k3v, k3n, k4q, k4v, k4n;
  VectorXd qd0, qdd0, qd_h, qdd_h, qd_1, qdd_1, e2_0;
  explicit Worker(const Robot& r) : data(r.model) {
    const int n = r.n;
    for (VectorXd* x : {&q, &v, &nu, &qs, &vs, &nus, &tau, &rate, &rhs, &k1q, &k1v, &k1n, &k2q,
                        &k2v, &k2n, &k3q, &k3v, &k3n, &k4q, &k4v, &k4n, &qd0, &qdd0, &qd_h,
                        &qdd_h, &qd_1, &qdd_1, &e2_0})
      x->setZero(n);
    qp.setZero(r.model.nq);
  }
};

inline void reference(const Desired& d, double t, VectorXd& qd, VectorXd& qd_dot) {
  for (int j = 0; j < qd.size(); ++j) {
    const double arg = d.freq[j] * t + d.phase[j];
    qd[j] = d.amp[j] * std::sin(arg) + d.off[j];
    qd_dot[j] = d.amp[j] * d.freq[j] * std::cos(arg);
  }
}

// The state derivative (qdot, qddot, nu_dot) at (q, v, nu) against the reference (qd, qd_dot).
inline void rhs(const Loop& L, Worker& w, double ks1, double beta1, double alpha2,
                const VectorXd& qd, const VectorXd& qd_dot, const VectorXd& q, const VectorXd& v,
                const VectorXd& nu, VectorXd& dq, VectorXd& dv, VectorXd& dnu) {
  const Robot& r = L.r;
  const int n = r.n;
  for (int j = 0; j < n; ++j) {
    const double e1 = qd[j] - q[j];
    const double e2 = (qd_dot[j] - v[j]) + L.alpha1 * e1;
    double tau = ks1 * (e2 - w.e2_0[j]) + nu[j];
    dnu[j] = ks1 * alpha2 * e2 + beta1 * sgn(e2);
    const double lim = L.limit[j];
    if (tau > lim) tau = lim;
    if (tau < -lim) tau = -lim;
    w.rhs[j] = tau - r.b[j] * v[j] - r.f[j] * sgn(v[j]);
  }
  if (r.has_continuous) {
    for (int j = 0; j < n; ++j) {
      if (r.kinds[j] == Kind::Continuous) {
        w.qp[r.idx_q[j]] = std::cos(q[j]);
        w.qp[r.idx_q[j] + 1] = std::sin(q[j]);
      } else {
        w.qp[r.idx_q[j]] = q[j];
      }
    }
    pinocchio::aba(r.model, w.data, w.qp, v, w.rhs);
  } else {
    pinocchio::aba(r.model, w.data, q, v, w.rhs);
  }
  dq = v;
  dv = w.data.ddq;
}

// The MRSE of one gain set (+inf if the run diverges); `steps_done` counts the RK4 steps taken.
double closed_loop(const Loop& L, Worker& w, const std::vector<double>& g, long& steps_done) {
  const int n = L.r.n;
  const double ks1 = g[0] + 1.0, beta1 = g[1], alpha2 = g[2];
  const double h = L.dt, half = 0.5 * h, sixth = h / 6.0;
  reference(L.des, 0.0, w.qd0, w.qdd0);
  if (L.start_zero) {
    w.q.setZero();
    w.v.setZero();
  } else {
    w.q = w.qd0;
    w.v = w.qdd0;
  }
  w.nu.setZero();
  for (int j = 0; j < n; ++j) w.e2_0[j] = (w.qdd0[j] - w.v[j]) + L.alpha1 * (w.qd0[j] - w.q[j]);
  double total = 0.0;
  for (long i = 0; i < L.steps; ++i) {
    const double t0 = i * h, t1 = (i + 1) * h;
    reference(L.des, t0 + 0.5 * h, w.qd_h, w.qdd_h);
    reference(L.des, t1, w.qd_1, w.qdd_1);
    rhs(L, w, ks1, beta1, alpha2, w.qd0, w.qdd0, w.q, w.v, w.nu, w.k1q, w.k1v, w.k1n);
    w.qs = w.q + half * w.k1q;
    w.vs = w.v + half * w.k1v;
    w.nus = w.nu + half * w.k1n;
    rhs(L, w, ks1, beta1, alpha2, w.qd_h, w.qdd_h, w.qs, w.vs, w.nus, w.k2q, w.k2v, w.k2n);
    w.qs = w.q + half * w.k2q;
    w.vs = w.v + half * w.k2v;
    w.nus = w.nu + half * w.k2n;
    rhs(L, w, ks1, beta1, alpha2, w.qd_h, w.qdd_h, w.qs, w.vs, w.nus, w.k3q, w.k3v, w.k3n);
    w.qs = w.q + h * w.k3q;
    w.vs = w.v + h * w.k3v;
    w.nus = w.nu + h * w.k3n;
    rhs(L, w, ks1, beta1, alpha2, w.qd_1, w.qdd_1, w.qs, w.vs, w.nus, w.k4q, w.k4v, w.k4n);
    w.q += sixth * (w.k1q + 2.0 * w.k2q + 2.0 * w.k3q + w.k4q);
    w.v += sixth * (w.k1v + 2.0 * w.k2v + 2.0 * w.k3v + w.k4v);
    w.nu += sixth * (w.k1n + 2.0 * w.k2n + 2.0 * w.k3n + w.k4n);
    steps_done = i + 1;
    double sq = 0.0;
    bool ok = true;
    for (int j = 0; j < n; ++j) {
      const double e = w.qd_1[j] - w.q[j];
      sq += e * e;
      // Not finite (NaN fails <=) or out of the bound: diverged.
      ok = ok && std::abs(w.q[j]) <= L.bound && std::abs(w.v[j]) <= L.bound &&
           std::abs(w.nu[j]) <= L.bound;
    }
    if (!ok) return INF;
    total += std::sqrt(sq);
    w.qd0 = w.qd_1;
    w.qdd0 = w.qdd_1;
  }
  const double mrse = total / L.steps;
  return std::isfinite(mrse) ? mrse : INF;
}

std::string json_list(const VectorXd& v) {
  std::ostringstream s;
  s.precision(17);
  s << "[";
  for (int j = 0; j < v.size(); ++j) {
    if (j) s << ", ";
    if (std::isfinite(v[j])) s << v[j]; else s << "null";
  }
  s << "]";
  return s.str();
}

std::string json_str(const std::string& x) {
  std::string o = "\"";
  for (char c : x) {
    if (c == '"' || c == '\\') o += '\\';
    o += c;
  }
  return o + "\"";
}

}  // namespace

int main(int argc, char** argv) {
  try {
    Options o = parse_args(argc, argv);
    Robot r = load(o);
    Desired des = default_desired(r);
    override_list(des.amp, o.amplitude, "amplitude");
    override_list(des.freq, o.frequency, "frequency");
    override_list(des.phase, o.phase, "phase");
    override_list(des.off, o.offset, "offset");

    // Torque limits: the URDF's <limit effort> (inf where 0 or missing), none, or a list.
    VectorXd limit = VectorXd::Constant(r.n, INF);
    if (o.torque_limit == "urdf") {
      for (int j = 0; j < r.n; ++j)
        if (r.effort[j] > 0.0) limit[j] = r.effort[j];
    } else if (o.torque_limit != "none" && !o.torque_limit.empty()) {
      override_list(limit, o.torque_limit, "torque-limit");
    }

    std::vector<std::vector<double>> gains = o.gains;
    if (!o.gains_file.empty()) {
      auto g = read_gains_file(o.gains_file);
      gains.insert(gains.end(), g.begin(), g.end());
    }
    if (gains.empty() || o.particles > 0) {
      auto g = random_gains(o.particles > 0 ? o.particles : 256, o.seed, o.box_lo, o.box_hi);
      gains.insert(gains.end(), g.begin(), g.end());
    }
    const long P = (long)gains.size();

    const double aba_check = aba_armature_check(r);
    Loop L{r, des, limit, o.dt, o.alpha1, o.bound, o.steps, o.start == "zero"};
    const int K = std::min<long>(o.threads, P);
    std::vector<double> mrse(P);
    std::vector<long> done(P);

    auto run_all = [&]() {
      std::atomic<long> next(0);
      auto work = [&]() {
        Worker w(r);
        for (long i; (i = next.fetch_add(1)) < P;) mrse[i] = closed_loop(L, w, gains[i], done[i]);
      };
      if (K <= 1) {
        work();
      } else {
        std::vector<std::thread> pool;
        for (int k = 0; k < K; ++k) pool.emplace_back(work);
        for (auto& t : pool) t.join();
      }
    };

    // Warm-up (caches, page faults), untimed: one gain set.
    {
      Worker w(r);
      long d = 0;
      closed_loop(L, w, gains[0], d);
    }
    double best = INF;
    for (int rep = 0; rep < o.repeat; ++rep) {
      auto t0 = std::chrono::steady_clock::now();
      run_all();
      auto t1 = std::chrono::steady_clock::now();
      best = std::min(best, std::chrono::duration<double>(t1 - t0).count());
    }
    long diverged = 0, steps_taken = 0;
    for (long i = 0; i < P; ++i) {
      diverged += !std::isfinite(mrse[i]);
      steps_taken += done[i];
    }

    std::ostringstream js;
    js.precision(17);
    js << "{\"peer\": \"pinocchio\", \"robot\": " << json_str(r.name)
       << ", \"urdf\": " << json_str(o.urdf) << ", \"tip\": " << json_str(r.tip)
       << ", \"joints\": " << r.n << ", \"joint_names\": [";
    for (int j = 0; j < r.n; ++j) js << (j ? ", " : "") << json_str(r.joint_names[j]);
    js << "], \"armature\": " << o.armature << ", \"dt\": " << o.dt
       << ", \"P\": " << P << ", \"steps\": " << o.steps << ", \"threads\": " << K
       << ", \"repeat\": " << o.repeat << ", \"seconds\": " << best
       << ", \"particle_steps_per_second\": " << (double)P * (double)o.steps / best
       << ", \"diverged\": " << diverged << ", \"steps_taken\": " << steps_taken
       << ", \"aba_armature_rel_err\": " << aba_check
       << ", \"desired\": {\"amplitude\": " << json_list(des.amp)
       << ", \"frequency\": " << json_list(des.freq) << ", \"phase\": " << json_list(des.phase)
       << ", \"offset\": " << json_list(des.off) << "}"
       << ", \"torque_limit\": " << json_list(limit) << ", \"damping\": " << json_list(r.b)
       << ", \"friction\": " << json_list(r.f) << ", \"first\": [";
    for (long i = 0; i < std::min<long>(o.print_mrse, P); ++i) {
      js << (i ? ", " : "") << "{\"gains\": [" << gains[i][0] << ", " << gains[i][1] << ", "
         << gains[i][2] << "], \"mrse\": ";
      if (std::isfinite(mrse[i])) js << mrse[i]; else js << "null";
      js << "}";
    }
    js << "]}";
    std::cout << js.str() << std::endl;
    if (aba_check > 1e-9) {
      std::cerr << "pinocchio_rise: aba does not use model.armature as expected (rel err "
                << aba_check << ")\n";
      return 2;
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "pinocchio_rise: " << e.what() << "\n";
    return 1;
  }
}
