//! The floating-point operations of one particle-step of the shader, counted in its IR (naga,
//! the translator wgpu runs): every +, −, ×, ÷ and √ on float values, one per vector
//! component, fma as 2 and dot(a, b) of n components as 2n − 1; negation, floor, abs, min,
//! max, comparisons and selects as none. The rules of the CPU count (`model::real::counting`),
//! applied to the shader's own sin_cos instead of a fixed 49 per call.

use naga::valid::{Capabilities, ModuleInfo, ValidationFlags, Validator};
use naga::{BinaryOperator, Block, Expression, Function, Handle, MathFunction, Module, Statement};
use naga::{ScalarKind, TypeInner};
use rise_pso::eval::gpu::shader::assemble;
use rise_pso::eval::gpu::{SHADER_F32_FLOPS_PER_PARTICLE_STEP, SHADER_F64_FLOPS_PER_PARTICLE_STEP};

/// The paper's kernel with one closed loop per invocation (no LANES4): every `lane` is one
/// real, so every operation counts once. `F64` selects the f64 prelude.
fn module(defines: &[&str]) -> (Module, ModuleInfo) {
    let src = assemble("closed_loop", defines).expect("the kernel assembles");
    let module = naga::front::wgsl::parse_str(&src).expect("the shader parses");
    let info = Validator::new(ValidationFlags::all(), Capabilities::all())
        .validate(&module)
        .expect("the shader validates");
    (module, info)
}

fn function(m: &Module, name: &str) -> Handle<Function> {
    m.functions
        .iter()
        .find(|(_, f)| f.name.as_deref() == Some(name))
        .map(|(h, _)| h)
        .unwrap_or_else(|| panic!("no function {name} in the shader"))
}

/// Float components of a type (0 for anything else).
fn float_components(t: &TypeInner) -> u64 {
    match *t {
        TypeInner::Scalar(s) if s.kind == ScalarKind::Float => 1,
        TypeInner::Vector { size, scalar } if scalar.kind == ScalarKind::Float => size as u64,
        _ => 0,
    }
}

/// Operations of expression `h` of `f` itself.
fn expression_flops(
    m: &Module,
    info: &ModuleInfo,
    f: Handle<Function>,
    h: Handle<Expression>,
) -> u64 {
    let fi = &info[f];
    let ty = |e: Handle<Expression>| fi[e].ty.inner_with(&m.types);
    let comps = float_components(ty(h));
    match m.functions[f].expressions[h] {
        Expression::Binary {
            op:
                BinaryOperator::Add
                | BinaryOperator::Subtract
                | BinaryOperator::Multiply
                | BinaryOperator::Divide,
            ..
        } => comps,
        Expression::Math {
            fun: MathFunction::Sqrt,
            ..
        } => comps,
        Expression::Math {
            fun: MathFunction::Fma,
            ..
        } => 2 * comps,
        Expression::Math {
            fun: MathFunction::Dot,
            arg,
            ..
        } => 2 * float_components(ty(arg)) - 1,
        _ => 0,
    }
}

/// The calls of a block. Branches are allowed only where they hold no operation and no call
/// (naga lowers `a || b` to an `if`), and loops not at all, so that one call of a function is
/// one well-defined count.
fn calls(
    m: &Module,
    info: &ModuleInfo,
    f: Handle<Function>,
    b: &Block,
    in_branch: bool,
    out: &mut Vec<Handle<Function>>,
) {
    for s in b.iter() {
        match s {
            Statement::Call { function, .. } => {
                assert!(!in_branch, "a call inside a branch");
                out.push(*function);
            }
            Statement::Emit(range) if in_branch => {
                for h in range.clone() {
                    assert_eq!(
                        expression_flops(m, info, f, h),
                        0,
                        "an operation inside a branch"
                    );
                }
            }
            Statement::Block(inner) => calls(m, info, f, inner, in_branch, out),
            Statement::If { accept, reject, .. } => {
                calls(m, info, f, accept, true, out);
                calls(m, info, f, reject, true, out);
            }
            Statement::Loop { .. } | Statement::Switch { .. } => {
                panic!("a counted function loops or switches")
            }
            _ => {}
        }
    }
}

/// Operations of one call of `f`, its callees included.
fn flops(m: &Module, info: &ModuleInfo, f: Handle<Function>) -> u64 {
    let fun = &m.functions[f];
    let own: u64 = fun
        .expressions
        .iter()
        .map(|(h, _)| expression_flops(m, info, f, h))
        .sum();
    let mut callees = Vec::new();
    calls(m, info, f, &fun.body, false, &mut callees);
    own + callees.into_iter().map(|c| flops(m, info, c)).sum::<u64>()
}

#[test]
fn the_counter_counts_what_a_hand_count_gives() {
    let (m, info) = module(&[]);
    // solve_inertia: six 2×2 cofactors (2 products, 1 difference: 18), the determinant
    // (3 products, 2 sums, 1 division: 6), three rows (3 products, 2 sums, 1 product: 18).
    assert_eq!(flops(&m, &info, function(&m, "solve_inertia")), 42);
    // f32 sin_cos: k (2), the reduction (6), r² (1), the sine r + r·r²·p(r²) with p of three
    // terms (3 + 4), the cosine 1 − ½r² + r²·r²·p(r²) (5 + 4), the quadrant k − 4·floor(k/4) (3).
    assert_eq!(flops(&m, &info, function(&m, "sin_cos")), 28);
    // accumulate (Kahan) on vec3: 4 operations per component.
    assert_eq!(flops(&m, &info, function(&m, "accumulate")), 12);
    // f64 sin_cos: the same k, reduction and r² (9), sine r + r·r²·p(r²) with p of eight
    // terms (3 + 14), cosine 1 + r²·p(r²) with p of nine terms (2 + 16), the quadrant (3);
    // the CPU's sin_cos is the same 47 and 2 sign products.
    let (m, info) = module(&["F64"]);
    assert_eq!(flops(&m, &info, function(&m, "sin_cos")), 47);
}

#[test]
fn shader_flops_per_particle_step() {
    for (name, defines, want) in [
        ("f32", &[][..], SHADER_F32_FLOPS_PER_PARTICLE_STEP),
        ("f64", &["F64"][..], SHADER_F64_FLOPS_PER_PARTICLE_STEP),
    ] {
        let (m, info) = module(defines);
        let count = |f: &str| flops(&m, &info, function(&m, f));
        // advance (one RK4 step, the divergence test, the MRSE term) and step_reference (the
        // reference's stage defects it derives): with one loop per invocation, both are per
        // particle-step.
        let step = count("advance") + count("step_reference");
        eprintln!(
            "shader {name} flops: one particle-step (advance + step_reference) {step}; \
             step_reference {}, rk4_step {}, \
             closed_loop_rhs {}, kinematics {}, sin_cos {}, error_dynamics {}, coriolis_times_qdot {}, \
             solve_inertia {}",
            count("step_reference"),
            count("rk4_step"),
            count("closed_loop_rhs"),
            count("kinematics"),
            count("sin_cos"),
            count("error_dynamics"),
            count("coriolis_times_qdot"),
            count("solve_inertia"),
        );
        // Four right-hand sides per RK4 step, as in the CPU reference.
        assert!(step > 4 * count("closed_loop_rhs"));
        assert_eq!(step, want, "{name}");
    }
}
