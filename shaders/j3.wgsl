// Module `j3` (assembled by src/eval/gpu/shader.rs). Joint-space vectors of lanes (J3) and their
// arithmetic.

// A joint-space vector, one `lane` per joint: joint j of each of the invocation's loops.
struct J3 { x: lane, y: lane, z: lane }

// The same vector in every lane.
fn j3(v: vec3<real>) -> J3 {
    return J3(lane(v.x), lane(v.y), lane(v.z));
}
fn add(a: J3, b: J3) -> J3 {
    return J3(a.x + b.x, a.y + b.y, a.z + b.z);
}
fn sub(a: J3, b: J3) -> J3 {
    return J3(a.x - b.x, a.y - b.y, a.z - b.z);
}
// A reference vector minus a lane vector, and plus one.
fn ref_sub(a: vec3<real>, b: J3) -> J3 {
    return J3(a.x - b.x, a.y - b.y, a.z - b.z);
}
fn ref_add(a: vec3<real>, b: J3) -> J3 {
    return J3(a.x + b.x, a.y + b.y, a.z + b.z);
}
fn sub_ref(a: J3, b: vec3<real>) -> J3 {
    return J3(a.x - b.x, a.y - b.y, a.z - b.z);
}
// c·a, with c the same for every joint.
fn scale(c: lane, a: J3) -> J3 {
    return J3(c * a.x, c * a.y, c * a.z);
}
