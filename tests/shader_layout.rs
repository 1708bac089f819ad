//! What WGSL and Rust share agrees: every record a kernel reads has, as naga lays out the
//! assembled kernel (the translator wgpu runs), the size and the member names, offsets and
//! sizes of its `#[repr(C)]` Pod type in src/sim/records.rs (`size_of`, `offset_of!`), in f64
//! and, for records of reals, halved in f32; the layout constants are the Rust ones; and the
//! chain kernel's `Link` holds `DEVICE_LINK` reals, as `model::chain::device_links` writes them.

use naga::valid::{Capabilities, ValidationFlags, Validator};
use naga::{Expression, Literal, Module, ScalarKind, TypeInner};
use rise_pso::eval::gpu::shader::{assemble, constant};
use rise_pso::model::chain::DEVICE_LINK;
use rise_pso::sim::records::{
    ArmCounts, ArmParams, ChainCounts, ChainParams, Params, PlantParams, Record, Segment,
    ARM_FIELDS, RECORD, TAU_NOM_RECORD,
};

/// Kernel `root`, after `header`, parsed and validated.
fn module(header: &str, root: &str, defines: &[&str]) -> Module {
    let src = format!(
        "{header}{}",
        assemble(root, defines).expect("the kernel assembles")
    );
    let module = naga::front::wgsl::parse_str(&src)
        .unwrap_or_else(|e| panic!("{root} {defines:?}: {}", e.emit_to_string(&src)));
    Validator::new(ValidationFlags::all(), Capabilities::all())
        .validate(&module)
        .unwrap_or_else(|e| panic!("{root} {defines:?} does not validate: {e:?}"));
    module
}

/// The members and size of struct `name` of `m`.
fn wgsl_struct<'m>(m: &'m Module, name: &str) -> (&'m [naga::StructMember], u32) {
    m.types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .and_then(|(_, t)| match &t.inner {
            TypeInner::Struct { members, span } => Some((&members[..], *span)),
            _ => None,
        })
        .unwrap_or_else(|| panic!("no struct {name} in the kernel"))
}

/// Record `R` and its WGSL struct in `m` (whose `real` is f64 if `f64`) agree.
fn check<R: Record>(m: &Module, f64: bool, at: &str) {
    let name = R::NAME;
    let (members, span) = wgsl_struct(m, name);
    let reals = R::FIELDS.iter().filter(|f| f.wgsl.contains("real")).count();
    assert!(
        reals == 0 || reals == R::FIELDS.len(),
        "{name}: a record is all reals (packed by precision) or all u32"
    );
    // A real is 8 bytes in the Rust record, 4 in an f32 kernel.
    let scale = |bytes: usize| if f64 || reals == 0 { bytes } else { bytes / 2 };
    let got: Vec<(&str, u32, u32)> = members
        .iter()
        .map(|mb| {
            let size = m.types[mb.ty].inner.size(m.to_ctx());
            (mb.name.as_deref().unwrap_or(""), mb.offset, size)
        })
        .collect();
    let want: Vec<(&str, u32, u32)> = R::FIELDS
        .iter()
        .map(|f| (f.name, scale(f.offset) as u32, scale(f.size) as u32))
        .collect();
    assert_eq!(got, want, "{at}: {name}'s members (name, offset, size)");
    assert_eq!(
        span as usize,
        scale(std::mem::size_of::<R>()),
        "{at}: {name}'s size"
    );
    // The description covers the Rust record, field for field.
    let last = R::FIELDS.last().expect("a record has fields");
    assert_eq!(last.offset + last.size, std::mem::size_of::<R>(), "{name}");
}

/// The value of `const name: u32` in `m`.
fn u32_constant(m: &Module, name: &str) -> usize {
    let c = m
        .constants
        .iter()
        .find(|(_, c)| c.name.as_deref() == Some(name))
        .map(|(_, c)| c)
        .unwrap_or_else(|| panic!("no constant {name} in the kernel"));
    match m.global_expressions[c.init] {
        Expression::Literal(Literal::U32(v)) => v as usize,
        ref e => panic!("{name} is {e:?}, not a u32"),
    }
}

/// Scalars in type `ty` of `m` (a bool counts one).
fn scalars(m: &Module, ty: naga::Handle<naga::Type>) -> usize {
    match &m.types[ty].inner {
        TypeInner::Scalar(_) => 1,
        TypeInner::Vector { size, .. } => *size as usize,
        TypeInner::Struct { members, .. } => members.iter().map(|mb| scalars(m, mb.ty)).sum(),
        t => panic!("a link holds no {t:?}"),
    }
}

const PRECISIONS: [(&[&str], bool); 2] = [(&[], false), (&["F64"], true)];

#[test]
fn the_paper_and_arm_kernels_records_are_the_rust_records() {
    for (defines, f64) in PRECISIONS {
        for root in ["closed_loop", "arm"] {
            let m = module("", root, defines);
            let at = format!("{root} {defines:?}");
            check::<Params>(&m, f64, &at);
            check::<PlantParams>(&m, f64, &at);
            check::<Segment>(&m, f64, &at);
            assert_eq!(u32_constant(&m, "RECORD"), RECORD, "{at}");
            assert_eq!(u32_constant(&m, "TAU_NOM_RECORD"), TAU_NOM_RECORD, "{at}");
        }
        let m = module("", "arm", defines);
        let at = format!("arm {defines:?}");
        check::<ArmParams>(&m, f64, &at);
        check::<ArmCounts>(&m, f64, &at);
        assert_eq!(u32_constant(&m, "ARM_FIELDS"), ARM_FIELDS, "{at}");
    }
}

#[test]
fn the_chain_kernels_records_and_link_are_the_rust_ones() {
    for (defines, f64) in PRECISIONS {
        for joints in [1, 7] {
            let m = module(&constant("NJ", joints), "chain", defines);
            let at = format!("chain {defines:?}, {joints} joints");
            check::<ChainParams>(&m, f64, &at);
            check::<Segment>(&m, f64, &at);
            check::<ChainCounts>(&m, f64, &at);
            assert_eq!(u32_constant(&m, "NJ"), joints, "{at}");
            assert_eq!(u32_constant(&m, "LINK"), DEVICE_LINK, "{at}");
            let link = m
                .types
                .iter()
                .find(|(_, t)| t.name.as_deref() == Some("Link"))
                .map(|(h, _)| h)
                .expect("the chain kernel has a Link");
            assert_eq!(scalars(&m, link), DEVICE_LINK, "{at}: the reals of a Link");
            // The last is the revolute flag, as device_links writes it.
            let TypeInner::Struct { members, .. } = &m.types[link].inner else {
                unreachable!()
            };
            let last = members.last().expect("a Link has members");
            assert!(matches!(
                m.types[last.ty].inner,
                TypeInner::Scalar(s) if s.kind == ScalarKind::Bool
            ));
        }
    }
}
