// Module `state` (assembled by src/eval/gpu/shader.rs). A closed loop between steps: Kahan sums,
// the divergence test, the loop state in `state`, the MRSE term, one step (advance) and the plant
// of a workgroup.

// Compensated (Kahan) accumulation: x += d, carrying the rounding error in c.
struct Acc { x: J3, c: J3 }

fn accumulate(s: Acc, d: J3) -> Acc {
    let y = sub(d, s.c);
    let t = add(s.x, y);
    return Acc(t, sub(sub(t, s.x), y));
}

// |x| ≤ b in every joint (NaN fails every comparison).
fn within(x: J3, b: lane) -> lane_bool {
    return (abs(x.x) <= b) & (abs(x.y) <= b) & (abs(x.z) <= b);
}

// The divergence test of sim/group/body.rs, on q, q̇ and ν.
fn within_bound(q: J3, qdot: J3, nu: J3, bound: real) -> lane_bool {
    let b = lane(bound);
    return within(q, b) & within(qdot, b) & within(nu, b);
}

// The invocation's closed loops between steps: e1, ė1, μ with their Kahan compensations, the
// MRSE sum and its compensation, whether the run is alive (1) or has left the bound (0), and
// e2(0). Kept in `state` between dispatches.
struct Loop { e1: Acc, e1_dot: Acc, mu: Acc, sum: lane, comp: lane, alive: lane, e2_0: J3 }

// The gain sets of the invocation's lanes: ks, β1, α2 and α1 (the controller's unless tuned).
struct GainLanes { ks: lane, beta1: lane, alpha2: lane, alpha1: lane }

// Which closed loops the invocation's lanes step: gain set g[j] of plant m is closed loop
// m·gain_count + g[j]; the lanes past the chunk's end repeat its last gain set (valid = false).
struct Lanes { g: array<u32, 4>, valid: array<bool, 4>, base: u32 }

fn lane_gains(l: Lanes) -> GainLanes {
    let a = gains[l.g[0]];
    let b = gains[l.g[1]];
    let c = gains[l.g[2]];
    let d = gains[l.g[3]];
    return GainLanes(gather(a.x, b.x, c.x, d.x), gather(a.y, b.y, c.y, d.y),
                     gather(a.z, b.z, c.z, d.z), gather(a.w, b.w, c.w, d.w));
}

// Field f (0..7) of the lanes' stored state, as (x, y, z) and w.
struct StateField { v: J3, w: lane }

fn load_field(l: Lanes, f: u32) -> StateField {
    let a = state[8u * (l.base + l.g[0]) + f];
    let b = state[8u * (l.base + l.g[1]) + f];
    let c = state[8u * (l.base + l.g[2]) + f];
    let d = state[8u * (l.base + l.g[3]) + f];
    return StateField(J3(gather(a.x, b.x, c.x, d.x), gather(a.y, b.y, c.y, d.y),
                         gather(a.z, b.z, c.z, d.z)), gather(a.w, b.w, c.w, d.w));
}

fn store_field(l: Lanes, f: u32, v: J3, w: lane) {
    for (var j = 0u; j < LANES; j++) {
        if (l.valid[j]) {
            state[8u * (l.base + l.g[j]) + f] =
                vec4<real>(lane_get(v.x, j), lane_get(v.y, j), lane_get(v.z, j), lane_get(w, j));
        }
    }
}

// The lanes' closed loops at the start of this dispatch.
fn load_loop(l: Lanes, g: GainLanes) -> Loop {
    if (segment.first == 1u) {
        let zero = j3(vec3<real>(ZERO));
        let e1 = Acc(j3(plant.e1_0.xyz), zero);
        let e1_dot = Acc(j3(plant.e1_dot_0.xyz), zero);
        let e2_0 = add(e1_dot.x, scale(g.alpha1, e1.x));
        // ν(0) = 0.
        let mu = Acc(sub_ref(scale(-(g.ks + ONE), e2_0), plant.gc3_tau0.yzw), zero);
        return Loop(e1, e1_dot, mu, lane(ZERO), lane(ZERO), lane(ONE), e2_0);
    }
    let s0 = load_field(l, 0u);
    let s1 = load_field(l, 1u);
    let s2 = load_field(l, 2u);
    return Loop(
        Acc(s0.v, load_field(l, 4u).v), Acc(s1.v, load_field(l, 5u).v),
        Acc(s2.v, load_field(l, 6u).v), s0.w, s1.w, s2.w, load_field(l, 3u).v,
    );
}

// The lanes' fitness after the last dispatch, their state after any other.
fn store_loop(l: Lanes, s: Loop) {
    if (segment.last == 1u) {
        let f = select(lane(-ONE), s.sum * params.dt_bound_inv_n.z, s.alive > lane(HALF));
        for (var j = 0u; j < LANES; j++) {
            if (l.valid[j]) {
                fitness[l.base + l.g[j]] = lane_get(f, j);
            }
        }
        return;
    }
    let zero = lane(ZERO);
    store_field(l, 0u, s.e1.x, s.sum);
    store_field(l, 1u, s.e1_dot.x, s.comp);
    store_field(l, 2u, s.mu.x, s.alive);
    store_field(l, 3u, s.e2_0, zero);
    store_field(l, 4u, s.e1.c, zero);
    store_field(l, 5u, s.e1_dot.c, zero);
    store_field(l, 6u, s.mu.c, zero);
}

fn rise_law(g: GainLanes, s: Loop) -> RiseLaw {
    return RiseLaw(g.ks + ONE, g.alpha1, g.alpha2, g.beta1, s.e2_0);
}

// ‖v‖.
fn norm(v: J3) -> lane {
    return sqrt(v.x * v.x + v.y * v.y + v.z * v.z);
}

// One RK4 step of sim/step.rs, the divergence test, and the step's MRSE term. A run that leaves
// the bound comes back with alive = 0 (its other fields are then of no use).
fn advance(law: RiseLaw, s: Loop, r: StepReference) -> Loop {
    let h = params.dt_bound_inv_n.x;
    let x = Stage(ref_sub(r.qd_dot0, s.e1_dot.x), s.e1.x, s.e1_dot.x, s.mu.x);
    let d = rk4_step(law, r, x, h, params.sixth.xy);
    let e1 = accumulate(s.e1, d.e1);
    let e1_dot = accumulate(s.e1_dot, d.e1_dot);
    let mu = accumulate(s.mu, d.mu);
    let ok = within_bound(ref_sub(r.qd1, e1.x), ref_sub(r.qd_dot1, e1_dot.x),
                          ref_add(r.tau_nom1, add(mu.x, scale(law.ks1, law.e2_0))),
                          params.dt_bound_inv_n.y);
    // ‖e1(t_i)‖, summed with Kahan compensation.
    let y = norm(e1.x) - s.comp;
    let t = s.sum + y;
    return Loop(e1, e1_dot, mu, t, (t - s.sum) - y, select(lane(ZERO), s.alive, ok), s.e2_0);
}

// This invocation's plant m (every workgroup serves one).
fn enter_plant(m: u32) {
    plant = plants[m];
    tau_nom_base = m * segment.table_len * TAU_NOM_RECORD;
}
