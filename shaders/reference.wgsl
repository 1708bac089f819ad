// Module `reference` (assembled by src/eval/gpu/shader.rs). The reference at the nodes and stages
// of one RK4 step, read from the host's table.

// sin and cos of q_d at one stage time.
struct RefTrig { s: vec3<real>, c: vec3<real> }

// The reference at one node t_n, where one RK4 step ends and the next begins.
struct Node { qd_dot: vec3<real>, qd_ddot: vec3<real>, trig: RefTrig }

// Four vec3 from three vec4 (a, b, c in xyz, d in the w's).
struct Vec3x4 { a: vec3<real>, b: vec3<real>, c: vec3<real>, d: vec3<real> }

fn vec3x4(i: u32) -> Vec3x4 {
    let x = table[i];
    let y = table[i + 1u];
    let z = table[i + 2u];
    return Vec3x4(x.xyz, y.xyz, z.xyz, vec3<real>(x.w, y.w, z.w));
}

// Record n's node t_n: (sin q_d, cos q_d, q̈_d | q̇_d).
fn node_at(n: u32) -> Node {
    let v = vec3x4(RECORD * n);
    return Node(v.d, v.c, RefTrig(v.a, v.b));
}

// The reference over one RK4 step, t_n to t_n+1 = t_n + h (record n, and record n + 1 for t_n+1).
struct StepReference {
    qd_dot0: vec3<real>,   // q̇_d at t_n, t_n + h/2, t_n+1
    qd_doth: vec3<real>,
    qd_dot1: vec3<real>,
    qd_ddot0: vec3<real>,  // q̈_d at the same times
    qd_ddoth: vec3<real>,
    qd_ddot1: vec3<real>,
    trig0: RefTrig,
    trigh: RefTrig,
    trig1: RefTrig,
    dtau_nom_h: vec3<real>, // τ_nom(t_n + h/2) − τ_nom(t_n), τ_nom the inverse dynamics on q_d
    dtau_nom_1: vec3<real>, // τ_nom(t_n+1) − τ_nom(t_n)
    // Stage defects of q_d (for e1) and of q̇_d (for ė1) for stages 2, 3, 4 and the update.
    de2: vec3<real>, de3: vec3<real>, de4: vec3<real>, de5: vec3<real>,
    dd2: vec3<real>, dd3: vec3<real>, dd4: vec3<real>, dd5: vec3<real>,
    qd1: vec3<real>,       // q_d(t_n+1) and τ_nom(t_n+1), for the divergence test
    tau_nom1: vec3<real>,
    node1: Node,           // t_n+1, the next step's node0
}

// Step n, given its first node (the previous step's node1, or node_at(n) for the first step
// of a dispatch): record n's half-step values, defects and q_d(t_n+1), and record n + 1's node.
// The defects of stages 3 and 4 follow from those of stage 2 and of the update:
//   D3 = D2 + (h/2)(q̇_d(t_n) − q̇_d(t_n + h/2)),  D4 = D5 + h (S − q̇_d(t_n + h/2)),
// S = (q̇_d(t_n) + 4 q̇_d(t_n + h/2) + q̇_d(t_n+1)) / 6, and the same for q̇_d with q̈_d. Their
// rounding only moves the points where stages 3 and 4 are evaluated (by ~1e-11 in f32), not
// what the update adds up.
fn step_reference(n: u32, node0: Node) -> StepReference {
    let b = RECORD * n;
    let half = vec3x4(b + 3u);
    let d = vec3x4(b + 6u);   // D2 and D5 of q_d (a, b), of q̇_d (c, d)
    let q = table[b + 9u];
    let qd1 = q.xyz;
    let node1 = node_at(n + 1u);
    let h = params.dt_bound_inv_n.x;
    let hh = HALF * h;
    let de3 = d.a + hh * (node0.qd_dot - half.d);
    let de4 = d.b + h * ((node0.qd_dot + 4.0 * half.d + node1.qd_dot) / SIX - half.d);
    let dd3 = d.c + hh * (node0.qd_ddot - half.c);
    let dd4 = d.d + h * ((node0.qd_ddot + 4.0 * half.c + node1.qd_ddot) / SIX - half.c);
    let p = tau_nom_base + TAU_NOM_RECORD * n;
    let t0 = tau_nom_table[p];
    let t1 = tau_nom_table[p + 1u];
    let t2 = tau_nom_table[p + 2u].x;
    return StepReference(
        node0.qd_dot, half.d, node1.qd_dot,
        node0.qd_ddot, half.c, node1.qd_ddot,
        node0.trig, RefTrig(half.a, half.b), node1.trig,
        t0.xyz, t1.xyz,
        d.a, de3, de4, d.b, d.c, dd3, dd4, d.d,
        qd1, vec3<real>(t0.w, t1.w, t2),
        node1,
    );
}
