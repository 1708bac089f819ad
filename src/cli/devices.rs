//! `rise-pso devices`: the GPU adapters wgpu finds.

use clap::Args;

use super::args::Format;
use crate::error::Result;
use crate::eval::gpu::list_adapters;
use crate::report::{self, json_line, print_stdout};

/// The flags of `rise-pso devices`.
#[derive(Args, Debug)]
pub struct DevicesArgs {
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
}

/// Prints the adapters [`list_adapters`] finds, best
/// first, as text or JSON.
pub fn exec(a: DevicesArgs) -> Result<()> {
    let all = list_adapters();
    match a.format {
        Format::Json => print_stdout(&json_line(&all)?),
        Format::Text => print_stdout(&report::devices::text(&all)),
    }
}
