/* rise-pso export (c): the sampled controller of panda-position-torque.json (tuned by rise-pso 0.1.0).
 * Robot 'panda', joints joint1, joint2, joint3, joint4, joint5, joint6, joint7.
 * Law: MuJoCo's position servo: tau = kp (q_d - q) - kv qdot.
 * Sampled every Ts = 0.002 s, the torque held until the next sample, clamped to +-L per joint.
 *
 * Use: rise_pso_init(&s) once, then rise_pso_step(&s, q, qdot, q_d, qdot_d, tau) once per
 * sample period from t = 0 (the first call sees the initial error) with the measured
 * q [rad], qdot [rad/s] and the reference; tau [N m] is what the joints receive.
 * C99, <math.h> only, no allocation. */
#ifndef RISE_PSO_EXPORT_H
#define RISE_PSO_EXPORT_H

#include <math.h>

#define RISE_PSO_N 7
#define RISE_PSO_SAMPLE_PERIOD 0.002

typedef struct {
    int started; /* 0 until the first sample */
} rise_pso_state;

static const double rise_pso_kp_[RISE_PSO_N] = {3549.8686934038947, 2643.3015608931846, 3182.722417272646, 2775.572419244843, 3184.2404878762454, 2427.6510017397813, 3309.2325400652103};
static const double rise_pso_kv_[RISE_PSO_N] = {190.75711511472062, 63.43726923002247, 187.36745958345347, 97.48161286456006, 250.31311183943203, 293.4455019913018, 96.38008274329803};
static const double rise_pso_limit_[RISE_PSO_N] = {87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0};

static inline double rise_pso_sgn_(double x) {
    return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0);
}

/* x clamped to [-l, l] (NaN stays NaN). */
static inline double rise_pso_clamp_(double x, double l) {
    double y = x > l ? l : x;
    return x < -l ? -l : y;
}

static inline void rise_pso_init(rise_pso_state *s) {
    s->started = 0;
}

static inline void rise_pso_step(rise_pso_state *s, const double q[RISE_PSO_N],
                                 const double qdot[RISE_PSO_N], const double q_d[RISE_PSO_N],
                                 const double qdot_d[RISE_PSO_N], double tau[RISE_PSO_N]) {
    int j;
    for (j = 0; j < RISE_PSO_N; ++j) {
        double e1 = q_d[j] - q[j];
        (void)qdot_d;
        double t;
        t = rise_pso_kp_[j] * e1 - rise_pso_kv_[j] * qdot[j];
        tau[j] = rise_pso_clamp_(t, rise_pso_limit_[j]);
    }
    s->started = 1;
}

#endif /* RISE_PSO_EXPORT_H */
