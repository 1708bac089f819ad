//! A successful run prints no `error:` line on stderr, also when the environment has no valid
//! XDG_RUNTIME_DIR: Mesa's implicit Vulkan layer VK_LAYER_MESA_device_select asks
//! libwayland-client for a compositor while wgpu enumerates the adapters, and libwayland says
//! `error: XDG_RUNTIME_DIR is invalid or not set in the environment.` unless the process has
//! a runtime folder (src/eval/gpu/adapter.rs gives it a private one). With RISE_PSO_REQUIRE_GPU
//! set, no adapter is a failure; without it, the GPU part says loudly that it skipped.

mod common;
use common::*;

use std::process::Output;

/// XDG_RUNTIME_DIR as a run sees it: removed, or set to something libwayland rejects.
#[derive(Clone, Copy, Debug)]
enum Xdg {
    Unset,
    Relative,
}

fn run_with(xdg: Xdg, args: &[&str]) -> Output {
    let mut cmd = bin();
    cmd.args(args);
    match xdg {
        Xdg::Unset => cmd.env_remove("XDG_RUNTIME_DIR"),
        Xdg::Relative => cmd.env("XDG_RUNTIME_DIR", "not-absolute"),
    };
    cmd.output().expect("run rise-pso")
}

/// Runs `args`, which must succeed without an `error:` line on stderr; returns stdout.
fn clean(xdg: Xdg, args: &[&str]) -> String {
    let o = run_with(xdg, args);
    let err = stderr(&o);
    assert!(o.status.success(), "{args:?} ({xdg:?}) failed: {err}");
    let bad: Vec<&str> = err.lines().filter(|l| l.contains("error:")).collect();
    assert!(
        bad.is_empty(),
        "{args:?} ({xdg:?}) printed {bad:?} on stderr:\n{err}"
    );
    stdout(&o)
}

/// Whether `devices` listed an adapter (after saying so when it did not).
fn listed_an_adapter(devices: &str) -> bool {
    let ok = devices
        .lines()
        .next()
        .is_some_and(|l| l.starts_with("name"))
        && devices.lines().count() > 1;
    if !ok {
        let msg = format!("`rise-pso devices` found no adapter: {devices}");
        if std::env::var_os("RISE_PSO_REQUIRE_GPU").is_some() {
            panic!("RISE_PSO_REQUIRE_GPU is set but {msg}");
        }
        eprintln!("\n!!!!! SKIPPED GPU TEST: {msg} !!!!!\n");
    }
    ok
}

#[test]
fn devices_and_a_gpu_evaluate_print_no_error_without_a_runtime_dir() {
    for xdg in [Xdg::Unset, Xdg::Relative] {
        let devices = clean(xdg, &["devices"]);
        // `--backend auto` either evaluates on a GPU or says, in one line, why not.
        let auto = clean(xdg, &["evaluate", "--horizon", "0.1", "--gains", "1,2,3"]);
        assert!(auto.starts_with("ks,beta1,alpha2,mrse\n"), "{auto}");
        if !listed_an_adapter(&devices) {
            continue;
        }
        let gpu = clean(
            xdg,
            &[
                "evaluate",
                "--backend",
                "gpu",
                "--horizon",
                "0.1",
                "--gains",
                "1,2,3",
            ],
        );
        assert!(gpu.starts_with("ks,beta1,alpha2,mrse\n1,2,3,"), "{gpu}");
    }
}

#[test]
fn backend_auto_still_says_where_it_went() {
    let o = run_with(
        Xdg::Unset,
        &["evaluate", "--horizon", "0.1", "--gains", "1,2,3"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    // Where auto went (`-> gpu (…)` or `-> cpu (…)`), after why the GPU failed if it did.
    assert!(
        lines
            .last()
            .is_some_and(|l| l.starts_with("rise-pso: backend auto -> ")),
        "{err}"
    );
    assert!(
        lines
            .iter()
            .all(|l| l.starts_with("rise-pso: backend auto")),
        "{err}"
    );
}
