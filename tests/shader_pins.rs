//! The assembled kernels return, bit for bit, what the concatenated kernels returned before the
//! shader was split into named modules (tests/data/shader_pins/README.md): the paper's kernel
//! from both starts and the real arm's kernel, in f32 and f64, one and four loops per
//! invocation. The bits depend on the driver, so on any adapter other than the one that made
//! them the test says so and checks nothing.

mod common;

use rise_pso::eval::gpu::list_adapters;

/// The driver the pins were made on.
const DRIVER: &str = "llvmpipe Mesa 22.3.6 (LLVM 15.0.6)";

#[test]
fn assembled_kernels_give_the_pinned_bits() {
    let adapters = list_adapters();
    if !adapters.iter().any(|a| a.driver == DRIVER && a.f64) {
        let msg = format!(
            "the pins are {DRIVER}'s; adapters here: {:?}",
            adapters.iter().map(|a| &a.driver).collect::<Vec<_>>()
        );
        if adapters.is_empty() && std::env::var_os("RISE_PSO_REQUIRE_GPU").is_some() {
            panic!("RISE_PSO_REQUIRE_GPU is set but there is no adapter ({msg})");
        }
        eprintln!("\n!!!!! SKIPPED SHADER PIN TEST: {msg} !!!!!\n");
        return;
    }
    let pins = common::data("shader_pins");
    let gains = pins.join("gains.csv");
    let real = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/real-arm-1ms.toml");
    let mut checked = 0;
    for p in ["f32", "f64"] {
        for l in ["1", "4"] {
            let base = [
                "evaluate",
                "--backend",
                "gpu",
                "--adapter",
                "llvmpipe",
                "--precision",
                p,
                "--loops-per-invocation",
                l,
                "--horizon",
                "2",
                "--gains-file",
                gains.to_str().unwrap(),
            ];
            let mut cases: Vec<(String, Vec<&str>)> = ["zero", "trajectory"]
                .iter()
                .map(|s| (format!("paper-{p}-{l}-{s}.csv"), vec!["--start", *s]))
                .collect();
            cases.push((
                format!("arm-{p}-{l}.csv"),
                vec!["--config", real, "--metrics"],
            ));
            for (file, extra) in cases {
                let args: Vec<&str> = base.iter().copied().chain(extra).collect();
                let out = common::run(&args);
                assert!(out.status.success(), "{file}: {}", common::stderr(&out));
                let want = std::fs::read_to_string(pins.join(&file)).unwrap();
                let got = common::stdout(&out);
                for (k, (g, w)) in got.lines().zip(want.lines()).enumerate() {
                    assert_eq!(g, w, "{file}, line {}", k + 1);
                }
                assert_eq!(got.lines().count(), want.lines().count(), "{file}");
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 12);
}
