//! This machine's peak floating-point throughput, the ceiling docs/performance.md's figures are set
//! against: independent chains of 256- and 512-bit vector multiplies and adds (what code
//! without FMAs can issue) and of FMAs, f32 and f64, on one thread and on every thread.
//! `cargo bench --bench peak`. x86-64 only (elsewhere it says so and exits).

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    /// Twelve independent chains, `n` rounds: six multiplies and six adds (`$plain`), or
    /// twelve FMAs (`$fused`), per round. Multiplying by one and adding zero (both from the
    /// caller, so the compiler cannot fold them) keeps every value normal.
    macro_rules! kernels {
        ($plain:ident, $fused:ident, $feat:literal, $vt:ty, $et:ty, $set1:ident, $mul:ident,
         $add:ident, $fma:ident) => {
            kernels!(@one $plain, false, $feat, $vt, $et, $set1, $mul, $add, $fma);
            kernels!(@one $fused, true, $feat, $vt, $et, $set1, $mul, $add, $fma);
        };
        (@one $name:ident, $use_fma:expr, $feat:literal, $vt:ty, $et:ty, $set1:ident,
         $mul:ident, $add:ident, $fma:ident) => {
            #[target_feature(enable = $feat)]
            pub unsafe fn $name(n: u64, one: $et, zero: $et) -> $et {
                let m = $set1(one);
                let z = $set1(zero);
                let mut a: [$vt; 12] = [$set1(1.5); 12];
                for _ in 0..n {
                    for (i, v) in a.iter_mut().enumerate() {
                        *v = if $use_fma {
                            $fma(*v, m, z)
                        } else if i % 2 == 0 {
                            $mul(*v, m)
                        } else {
                            $add(*v, z)
                        };
                    }
                }
                let lanes: [[$et; std::mem::size_of::<$vt>() / std::mem::size_of::<$et>()]; 12] =
                    std::mem::transmute(a);
                lanes.iter().flatten().sum()
            }
        };
    }

    #[rustfmt::skip]
    mod instances {
        use super::*;
        kernels!(f32_256, f32_256_fma, "avx2,fma", __m256, f32, _mm256_set1_ps, _mm256_mul_ps, _mm256_add_ps, _mm256_fmadd_ps);
        kernels!(f64_256, f64_256_fma, "avx2,fma", __m256d, f64, _mm256_set1_pd, _mm256_mul_pd, _mm256_add_pd, _mm256_fmadd_pd);
        kernels!(f32_512, f32_512_fma, "avx512f", __m512, f32, _mm512_set1_ps, _mm512_mul_ps, _mm512_add_ps, _mm512_fmadd_ps);
        kernels!(f64_512, f64_512_fma, "avx512f", __m512d, f64, _mm512_set1_pd, _mm512_mul_pd, _mm512_add_pd, _mm512_fmadd_pd);
    }
    use instances::*;

    /// (name, needs AVX-512, lanes, flops per lane per chain per round, kernel).
    pub type Kernel = fn(u64) -> f64;
    pub fn kernels() -> Vec<(&'static str, bool, u64, u64, Kernel)> {
        use std::hint::black_box;
        // SAFETY (all): called only where main has checked the CPU has the features.
        vec![
            ("f32 256-bit mul/add", false, 8, 1, |n| unsafe {
                f64::from(f32_256(n, black_box(1.0), black_box(0.0)))
            }),
            ("f32 256-bit fma", false, 8, 2, |n| unsafe {
                f64::from(f32_256_fma(n, black_box(1.0), black_box(0.0)))
            }),
            ("f32 512-bit mul/add", true, 16, 1, |n| unsafe {
                f64::from(f32_512(n, black_box(1.0), black_box(0.0)))
            }),
            ("f32 512-bit fma", true, 16, 2, |n| unsafe {
                f64::from(f32_512_fma(n, black_box(1.0), black_box(0.0)))
            }),
            ("f64 256-bit mul/add", false, 4, 1, |n| unsafe {
                f64_256(n, black_box(1.0), black_box(0.0))
            }),
            ("f64 256-bit fma", false, 4, 2, |n| unsafe {
                f64_256_fma(n, black_box(1.0), black_box(0.0))
            }),
            ("f64 512-bit mul/add", true, 8, 1, |n| unsafe {
                f64_512(n, black_box(1.0), black_box(0.0))
            }),
            ("f64 512-bit fma", true, 8, 2, |n| unsafe {
                f64_512_fma(n, black_box(1.0), black_box(0.0))
            }),
        ]
    }
}

#[cfg(target_arch = "x86_64")]
fn main() {
    use std::time::Instant;
    if !(is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")) {
        println!("peak: this CPU has no AVX2/FMA; nothing measured");
        return;
    }
    let avx512 = is_x86_feature_detected!("avx512f");
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    const ROUNDS: u64 = 40_000_000;
    println!(
        "peak floating-point throughput, GFLOP/s (FMA = 2), best of 3; {threads} threads available"
    );
    println!(
        "{:<22} {:>10} {:>12}",
        "kernel",
        "1 thread",
        format!("{threads} threads")
    );
    for (name, needs512, lanes, per, kernel) in x86::kernels() {
        if needs512 && !avx512 {
            println!("{name:<22} {:>10} {:>12}", "no AVX-512", "");
            continue;
        }
        let flops = |t: usize| (t as u64 * ROUNDS * 12 * lanes * per) as f64;
        let run = |t: usize| {
            (0..3)
                .map(|_| {
                    let start = Instant::now();
                    let sums: Vec<f64> = std::thread::scope(|s| {
                        let hs: Vec<_> = (0..t).map(|_| s.spawn(|| kernel(ROUNDS))).collect();
                        hs.into_iter()
                            .map(|h| h.join().unwrap_or(f64::NAN))
                            .collect()
                    });
                    assert!(sums.iter().all(|x| x.is_finite()));
                    flops(t) / start.elapsed().as_secs_f64() / 1e9
                })
                .fold(0.0, f64::max)
        };
        println!("{name:<22} {:>10.1} {:>12.1}", run(1), run(threads));
    }
}

#[cfg(not(target_arch = "x86_64"))]
fn main() {
    println!("peak: x86-64 only; nothing measured on this architecture");
}
