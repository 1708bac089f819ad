// sin_cos of the precision prelude (on lanes1.wgsl's lane) over an array: lets the host test the trigonometry (f32 and f64).
#import prelude
#import lanes
@group(0) @binding(0) var<storage, read> xs: array<real>;
@group(0) @binding(1) var<storage, read_write> out: array<vec2<real>>;

@compute @workgroup_size(64)
fn sin_cos_check(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i < arrayLength(&xs)) {
        let sc = sin_cos(xs[i]);
        out[i] = vec2<real>(sc.s, sc.c);
    }
}
